# MTS press: the MR damper's coil is switched on at t = 0.5 s. The damper's fluid then yields only
# above a force: the load_friction effect of the press's library (hil_plant.rigs.mts_press.effects,
# a Bouc-Wen yield force), the same form and parameters the gap diagnosis fits on the 1 A run, here
# at 1.2 kN, ramped in over 0.2 s. At rest nothing shows: the yield force appears only with motion.
# Under a displacement sine the load cell reads it on top of the viscous force, +-1.2 kN with the
# sign of the velocity; the press's displacement loop hardly notices (its velocity stiffness is
# 1e6 N s/m: 1.2 kN costs 1.2 mm/s; the displacement moves by 0.03 mm).
#
#   hil-plant simulate mts_press --scenario configs/scenarios/mts_press_sine.yaml \
#       --faults configs/faults/mts_press_damper_yield_effect.yaml --out press_yield.csv
description: the MR damper's coil on at 0.5 s, a 1.2 kN yield force ramped in over 0.2 s
faults:
  - id: coil_on
    kind: effect
    target: load_friction
    set: {gap_load_yield_N: 1200.0}
    at_s: 0.5
    ramp_s: 0.2
