# Broken on purpose: a negative duration
duration_s: -1.0
inputs:
  valve_current_mA: {kind: constant, value: 3.0}
