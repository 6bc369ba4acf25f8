# Broken on purpose: NaN as a trigger time
faults:
  - id: f1
    kind: stuck
    target: speed_rad_s
    at_s: .nan
