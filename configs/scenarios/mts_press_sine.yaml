# MTS press: a 5 mm, 1 Hz displacement sine commanded to the press's own loop (no outer controller),
# as the MR damper tests drive it: the damper's velocity changes sign twice a cycle, so a yield
# force (the load_friction effect) shows as a hysteresis loop in force against velocity.
duration_s: 2.0
inputs:
  position_cmd_mm: {kind: sine, amplitude: 5.0, frequency_hz: 1.0}
