# Rotary rig, open loop: a multisine of +-3 % on the spool command (0.5 to 20 Hz) for 3 s. A few
# percent of opening holds the spring against the vane's leakage, so the shaft swings between -15
# and +6 degrees at up to 70 deg/s: a log rich enough for the gap diagnosis, and quick to simulate.
#
#   hil-plant simulate rotary --scenario valve_multisine.yaml --out rotary_run.csv
#   hil-plant diagnose rotary --measured rotary_run.csv --report diag
duration_s: 3.0
inputs:
  valve_cmd_pct: {kind: multisine, amplitude: 3.0, frequencies_hz: [0.5, 1.3, 3.1, 7.0, 20.0]}
