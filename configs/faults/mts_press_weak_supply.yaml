# MTS press: the hydraulic power unit's pressure sags to a quarter (a pump losing delivery, an
# accumulator run empty). The servo-valve's flow gain falls with the square root of the pressure
# drop across it, and the press's own displacement loop gain K with it: K halves. At a constant
# setpoint nothing moves and nothing shows; a displacement step under the reference PI overshoots
# by 8 % and settles within 2 % in 0.18 s instead of 0.10 s (its zero no longer cancels the press's
# pole): configs/acceptance/mts_press_displacement.yaml judges that step.
#
#   hil-plant run mts_press --simulated-time --duration 1 --faults configs/faults/mts_press_weak_supply.yaml
description: press loop gain to 50 % (supply pressure at a quarter) from the start, permanent
faults:
  - id: weak_supply
    kind: supply_drop
    target: loop_gain_1_s
    factor: 0.5
    at_s: 0.0
