# Broken on purpose: an unknown fault kind
faults:
  - id: f1
    kind: gremlin
    target: speed_rad_s
    at_s: 0.1
