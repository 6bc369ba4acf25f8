# Broken on purpose: NaN as a step value
duration_s: 1.0
inputs:
  valve_current_mA: {kind: step, initial: 3.0, final: .nan, at_s: 0.5}
