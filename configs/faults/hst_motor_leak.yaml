# The motor's cross-port leakage grows thirtyfold over 0.5 s from t = 1 s (worn valve plate): at
# 50 rad/s the leak takes about 15 % of the valve flow. The reference controller holds the speed
# with about 1 mA more valve current; the speed dips by half a rad/s while the leak ramps in.
#
#   hil-plant run hst --simulated-time --duration 3 --faults configs/faults/hst_motor_leak.yaml
description: internal (cross-port) leakage of the motor increases 30 times, ramped over 0.5 s, permanent
faults:
  - id: motor_leak
    kind: leakage
    target: Ripl_Nsm5           # Ripl falls to Ripl / 30; the leak conductance ramps linearly
    leakage_factor: 30
    at_s: 1.0
    ramp_s: 0.5
