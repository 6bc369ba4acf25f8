# Broken on purpose: an unknown input kind
duration_s: 1.0
inputs:
  valve_current_mA: {kind: sawtooth, low: 3.0, high: 8.0}
