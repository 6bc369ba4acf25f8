# Acceptance plan: fault handling of a speed controller on the hst plant. Each step injects a fault
# through a fault script (hil_plant.faults; inline or a file of configs/faults/, its at_s counted
# from the step's start) and judges how the closed loop rides it out and recovers.
#
#   hil-plant accept configs/acceptance/hst_faults.yaml --controller reference --report out/faults
#
# 1. The valve command falls silent for 0.2 s (a broken connector, a stalled task). The plant's RX
#    supervision must reach its safe state (valve 0 mA, State Safe) within three 1 ms command
#    cycles; the controller, which still runs and sees PlantStatus State Safe, must hold its
#    integral so that the speed comes back without a surge when the frames return.
#    Reference: Safe 2 ms after the first missing frame; with both motor ports closed the speed
#    falls to 0 within the fault; when the link returns it recovers from 0 to 50 rad/s with a
#    28 % overshoot (14 rad/s), within 5 % after 0.21 s and within 2 % after 0.26 s. A controller
#    that integrates on while Safe (testing_controllers.IgnoresSafeStateController) comes back with
#    a wound-up integral: overshoot 53 %. The limits: 40 %, 0.4 s, 0.45 s. The valve closing at
#    full speed spikes the motor inlet pressure to 106 bar, above the supply: the limit is 110 bar,
#    on the supply side (p_motor_in_bar, p_pump_bar). The closed valve also traps the motor outlet,
#    which the still turning motor pumps to 338 bar (t = 1.106 s, 19 frames over 110 bar): the safe
#    state stops the flow, not the shaft, and the model has no port relief valve to cap it.
# 2. The supply pressure sags to 40 % for 1 s (configs/faults/hst_supply_drop.yaml, at_s counted
#    from the step). A PI needs about twice the current and its integral overshoots by 14 rad/s
#    when the pressure returns: limits allow 25 rad/s, and require recovery within 0.5 s of the
#    supply's return (reference: 0.20 s).
name: hst_faults
description: command link loss (safe state) and supply pressure drop under speed control
config: hst
signal: speed_rad_s
initial:
  setpoint: 50.0
  load_resistance_Nsm5: 7.5e9
settle_s: 1.0
criteria:
  pressure_limit_bar: {max: 110.0, signals: [p_motor_in_bar, p_pump_bar]}
steps:
  - name: valve command silent for 0.2 s
    duration_s: 1.3
    faults:
      description: HstValveCmd lost on its way to the plant
      faults:
        - id: command_silent
          kind: silent
          target: HstValveCmd
          at_s: 0.1
          duration_s: 0.2
    criteria:
      time_to_safe_state_s: {max: 0.01, states: [Safe]}
      overshoot_pct: 40.0
      settling_time_s: {max: 0.4, band_pct: 5}
      recovery_time_s: {max: 0.45, band_pct: 2}
      steady_state_error: {max: 0.3, window_s: 0.2}
  - name: supply pressure down to 40 % for 1 s
    duration_s: 2.8
    faults: ../faults/hst_supply_drop.yaml
    criteria:
      recovery_time_s: {max: 0.5, band_pct: 2}
      max_deviation: 25.0
      steady_state_error: {max: 0.3, window_s: 0.2}
