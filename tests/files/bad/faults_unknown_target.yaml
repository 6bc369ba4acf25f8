# Broken on purpose: a target the plant does not have
faults:
  - id: f1
    kind: stuck
    target: position_mm
    at_s: 0.1
