# The supply pressure sags from 100 to 40 bar within 0.2 s at t = 1 s and comes back at t = 2 s
# (a failing supply pump or an unloading valve). The valve passes less flow at the same current:
# the controller roughly doubles the current (about 9 mA), the speed dips to about 44 rad/s, and
# when the pressure returns the wound-up integral overshoots to about 63 rad/s.
#
#   hil-plant run hst --simulated-time --duration 3 --faults configs/faults/hst_supply_drop.yaml
description: supply pressure Psupl drops to 40 % for 1 s (ramp 0.2 s in; back at once when it ends)
faults:
  - id: supply_drop
    kind: supply_drop
    target: Psupl_Pa
    factor: 0.4
    at_s: 1.0
    ramp_s: 0.2
    duration_s: 1.0
