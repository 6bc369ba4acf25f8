# The issue's example: a valve current step 3 -> 8 mA at Rpl = 5e9 (Dasgupta 2006 Fig. 9 operating points)
duration_s: 2.0
inputs:
  valve_current_mA: {kind: step, initial: 3.0, final: 8.0, at_s: 0.5}
  load_resistance_Nsm5: {kind: constant, value: 5.0e9}
