# A spool command that changes every frame: chirp 0.5 -> 20 Hz, +-20 %, 10 kg
duration_s: 2.0
inputs:
  valve_cmd_pct: {kind: chirp, offset: 0.0, amplitude: 20.0, f0_hz: 0.5, f1_hz: 20.0}
  load_mass_kg: {kind: constant, value: 10.0}
