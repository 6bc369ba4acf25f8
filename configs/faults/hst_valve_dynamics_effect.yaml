# The servo-valve's pilot stage silts up from t = 1 s: its spool slows from the 100 Hz class to
# 15 Hz and loses most of its damping (zeta 0.7 -> 0.21), ramped in over 0.5 s. This is the
# valve_dynamics effect of the hst rig's library (hil_plant.rigs.hst.effects), the same form and
# parameters the gap diagnosis fits, attached to the rig's equations for the run. A speed loop
# tuned for the datasheet valve then rings after a load step: with the reference controller and a
# load step to Rpl = 2e10 N s/m^5 at t = 2 s, the speed dips to about 35 rad/s (fault-free: 48.7)
# and the motor inlet pressure swings over 95 bar, down to the cavitation floor.
#
#   hil-plant run hst --simulated-time --duration 3 --faults configs/faults/hst_valve_dynamics_effect.yaml
description: a silted pilot stage slows the servo-valve's spool to 15 Hz with little damping
faults:
  - id: slow_pilot
    kind: effect
    target: valve_dynamics
    set: {gap_spool_wn_ratio: 0.15, gap_spool_zeta_ratio: 0.3}
    at_s: 1.0
    ramp_s: 0.5
