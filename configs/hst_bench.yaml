# Plant hst on a test bench: the paper's rig (hst_dasgupta2006.yaml, every value and reason there)
# with the cross-port relief valves a real hydrostatic drive carries on its motor's ports. The paper
# models none, and its motor, braked by a controller through the valve's closed centre, pumps its
# outlet port to several hundred bar within milliseconds (417 bar on hst_speed's square wave with
# the reference controller); a bench's reliefs cap it. `hil-plant reproduce` keeps the paper's
# config, without them.
#
#   hil-plant run configs/hst_bench.yaml
#   hil-plant accept hst_speed --controller reference      (the plan runs on this config)
base: hst_dasgupta2006.yaml
description: Dasgupta 2006 servo-valve controlled motor with pump loading, with cross-port reliefs
effects:
  cross_port_relief:
    # CHOSEN: 120 bar, a fifth above the 100 bar supply, so that no driven motion reaches it (the
    # motor's ports stay below the supply while the valve feeds them) and only a braking motor does
    gap_port_relief_crack_Pa: 1.2e+7
    # CHOSEN: a valve that passes the motor's full flow (Dm w = 1.68e-6 m^3/rad x 100 rad/s =
    # 10 l/min) with 10 bar of override: K_r = 1.68e-4 / 1.0e6 m^3/(s Pa)
    gap_port_relief_gain_m3_s_Pa: 1.68e-10
