# A valve current that changes every frame, as a controller's output does: chirp 0.5 -> 20 Hz
# around 5.5 mA at Rpl = 5e9
duration_s: 4.0
inputs:
  valve_current_mA: {kind: chirp, offset: 5.5, amplitude: 2.5, f0_hz: 0.5, f1_hz: 20.0}
  load_resistance_Nsm5: {kind: constant, value: 5.0e9}
