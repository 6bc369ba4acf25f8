# Acceptance plan: displacement control of the MTS press pushing the MR damper (data/mts_mr_damper,
# 0 A calibration). The press closes its own displacement loop; the controller under test sends the
# displacement command (MtsPositionCmd) and reads the LVDT (MtsFeedbackFast), as an outer loop that
# removes the press's command offset and lag. Displacement steps of 1 and 2 mm (the data's runs stay
# within +-2.4 mm), a 2 Hz sine of 1 mm (a third of the press's own 6.3 Hz bandwidth), and a step
# while the supply is weak (the press's loop gain halved).
#
#   hil-plant accept configs/acceptance/mts_press_displacement.yaml --controller reference --report out/mts
#
# Limits against the reference PI (hil_plant.rigs.mts_press: Kp 1, Ki 40 /s) in simulated time,
# about twice its times and errors. What it scored:
#
#   steps 1, 2 mm   rise 0.045 s, overshoot 0 to 0.04 %, 2 % settling 0.10 s, error 0.0005 mm
#   sine            largest error 0.36 mm after the first period (the loop's phase lag at 2 Hz),
#                   IAE 0.39 mm s over 2 s
#   weak supply     overshoot 7.8 %, 2 % settling 0.18 s (the PI's zero no longer cancels the
#                   press's slower pole), error 0.0005 mm
#
# A 20x proportional gain (testing_controllers.HighGainController) overshoots 43 to 57 % and fails
# the overshoot of every step and the settling and steady-state error of the first two.
name: mts_press_displacement
description: MTS press displacement steps of 1 and 2 mm and a 2 Hz sine of 1 mm, MR damper at 0 A
config: mts_press
signal: position_mm
initial:
  setpoint: 0.0                  # mm: the press's zero, where the data's runs start
settle_s: 0.5
criteria:
  no_rx_timeout: true
steps:
  - name: step 0 -> 1 mm
    duration_s: 0.5
    setpoint: 1.0
    criteria: &step
      rise_time_s: 0.1
      overshoot_pct: 5.0
      settling_time_s: {max: 0.2, band_pct: 2}
      steady_state_error: {max: 0.01, window_s: 0.1}
  - name: step 1 -> -1 mm
    duration_s: 0.5
    setpoint: -1.0
    criteria: *step
  - name: step -1 -> 0 mm
    duration_s: 0.5
    setpoint: 0.0
    criteria: *step
  - name: sine 1 mm at 2 Hz
    duration_s: 2.0
    setpoint: {sine: {amplitude: 1.0, period_s: 0.5}}
    criteria:
      max_deviation: {max: 0.5, after_s: 0.5}
      iae: 0.5
  - name: weak supply, step 0 -> 1 mm
    duration_s: 0.6
    faults: ../faults/mts_press_weak_supply.yaml    # to the end of the plan
    setpoint: 1.0
    criteria:
      overshoot_pct: 15.0
      settling_time_s: {max: 0.3, band_pct: 2}
      steady_state_error: {max: 0.01, window_s: 0.1}
