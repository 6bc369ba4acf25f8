# MTS press: a 1 mm displacement command step at 0.2 s (the press's own loop, no outer controller):
# the displacement follows as the calibrated second-order loop, settling at command_gain times the
# command plus the recorded displacement's offset.
duration_s: 1.0
inputs:
  position_cmd_mm: {kind: step, initial: 0.0, final: 1.0, at_s: 0.2}
