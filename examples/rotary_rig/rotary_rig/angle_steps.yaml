# Acceptance plan of the rotary rig (examples/rotary_rig): angle control of the vane actuator
# against its torsion spring. Steps of 20 and 40 degrees out and back through the spring's rest,
# and a 1 Hz square wave of +-10 degrees. The chamber pressures must stay below 100 bar (the
# supply): a controller that rings pumps them above it.
#
#   hil-plant accept rotary_rig/angle_steps.yaml --controller reference --report out/rotary
#
# Limits against the reference PI (rotary_rig: Kp 3 %/deg, Ki 4 %/(deg s)) in simulated time, about
# twice its figures: rise 0.016 to 0.022 s, overshoot 0 to 3.1 %, 2 % settling 0.044 to 0.068 s;
# the error 0.5 s after the step 0.02 deg from rest but 0.47 deg after the 40 degree reversal (the
# integral must carry the valve's opening that feeds the vane's leakage from one side to the other);
# square wave: worst overshoot 2.7 %, IAE 1.3 deg s; peak pressure 83 bar. A 20x proportional gain
# (testing_controllers.HighGainController) overshoots 15 to 63 %, never settles and drives a chamber
# to 165 bar.
name: rotary_angle_steps
description: rotary rig, angle steps 0 -> 20 -> -20 -> 0 degrees and a 1 Hz square of +-10 degrees
config: rotary
signal: angle_deg
initial:
  setpoint: 0.0                  # degrees: the spring's rest
settle_s: 0.2
criteria:
  pressure_limit_bar: {max: 100.0}
  no_rx_timeout: true
steps:
  - name: step 0 -> 20 deg
    duration_s: 0.5
    setpoint: 20.0
    criteria: &step
      rise_time_s: 0.05
      overshoot_pct: 8.0
      settling_time_s: {max: 0.15, band_pct: 2}
      steady_state_error: {max: 1.0, window_s: 0.1}
  - name: step 20 -> -20 deg
    duration_s: 0.5
    setpoint: -20.0
    criteria: *step
  - name: step -20 -> 0 deg
    duration_s: 0.5
    setpoint: 0.0
    criteria: *step
  - name: square +-10 deg at 1 Hz
    duration_s: 2.0
    setpoint: {square: {low: -10.0, high: 10.0, period_s: 1.0}}
    criteria:
      rise_time_s: 0.05
      overshoot_pct: 8.0
      iae: 2.5
