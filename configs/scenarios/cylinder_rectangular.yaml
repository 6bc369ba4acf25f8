# Hancu 2005 Fig. 5: a rectangular signal to the valve spool, 10 kg load
duration_s: 1.5
inputs:
  valve_cmd_pct: {kind: square, low: -20.0, high: 20.0, period_s: 0.6, start_s: 0.1}
  load_mass_kg: {kind: constant, value: 10.0}
