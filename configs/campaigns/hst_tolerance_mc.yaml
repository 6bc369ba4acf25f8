# Campaign: the reference speed controller (hil_plant.controllers, PI) through the acceptance plan
# configs/acceptance/hst_speed.yaml over a 200-point Monte Carlo of the hst rig's tolerance band:
#
#   J      motor and load inertia, +-20 % of the paper's 0.014 kg m^2 (a load coupled or not)
#   leakage  external and cross-port leakage flow x0.3 .. x3, log-uniform (a worn or a new motor):
#          the leakage *resistances* Rlkg and Ripl are divided by the factor
#   supply 80 .. 110 bar (a pump's pressure compensator set low or high, against the nominal 100)
#
# The plan's pressure_limit_bar (99 bar on the motor inlet and the pump) is the bench's hardware
# rating, not a share of the supply, and it stays fixed on purpose: a point whose compensator is
# set above 99 bar fails it whatever the controller does. That is a finding of the sweep (a supply
# set high breaks the rating), not a controller fault; the report's points table and scatter show
# those points at the top of the supply axis, in bar.
#
#   hil-plant campaign configs/campaigns/hst_tolerance_mc.yaml --out out/hst_mc
#   hil-plant campaign configs/campaigns/hst_tolerance_mc.yaml --limit 10 --workers 2 --out out/quick
#
# Every draw follows from the seed and the point's index (hil_plant.campaign.expand), so a point
# is the same whether 10 or 200 are run, and a stopped campaign resumes from its folder.
name: hst_tolerance_mc
description: reference PI through hst_speed over J +-20 %, leakage x0.3-3, supply 80-110 bar
seed: 2026
produce: acceptance
acceptance:
  plan: ../acceptance/hst_speed.yaml
  controller: reference
  plots: true                    # a failing point's report has the acceptance plots
axes:
  monte_carlo:
    draws: 200
    variables:
      J: {distribution: uniform, low: 0.8, high: 1.2, scales: [J_kgm2]}
      leakage: {distribution: loguniform, low: 0.3, high: 3.0, divides: [Rlkg_Nsm5, Ripl_Nsm5]}
      Psupl_Pa: {distribution: uniform, low: 8.0e6, high: 1.1e7}     # 80 .. 110 bar
