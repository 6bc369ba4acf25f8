# Broken on purpose: an unknown key in a fault
faults:
  - id: f1
    kind: stuck
    target: speed_rad_s
    at_s: 0.1
    colour: red
