# Broken on purpose: faults given as a mapping
faults:
  f1: {kind: stuck}
