# Dasgupta 2006 Fig. 9: square-wave current 3-8 mA at Rpl = 5e9
duration_s: 4.0
inputs:
  valve_current_mA: {kind: square, low: 3.0, high: 8.0, period_s: 2.0, start_s: 0.5}
  load_resistance_Nsm5: {kind: constant, value: 5.0e9}
