# Broken on purpose: a period given as text
duration_s: 1.0
inputs:
  valve_current_mA: {kind: square, low: 3.0, high: 8.0, period_s: fast, start_s: 0.5}
