# Broken on purpose: an input the plant does not have
duration_s: 1.0
inputs:
  valve_cmd_pct: {kind: constant, value: 3.0}
