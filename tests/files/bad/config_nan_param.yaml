# Broken on purpose: NaN as a parameter
# Plant hst: servo-valve -> axial piston motor -> loading pump through a relief valve.
# Source: Dasgupta, Watton, Pan (2006), Mechanism and Machine Theory 41, 262-282, eqs. 3.1-3.8, 5.2.
# Every value is in SI units, the unit in the key. Values the paper gives carry its section; values it
# leaves open are marked CHOSEN with the reason.
plant: hst
description: Dasgupta 2006 servo-valve controlled motor with pump loading (Figs. 7-15)

params:
  # Valve flow constant (sec. 5.2). CHOSEN units: m^3/s per (mA * sqrt(Pa)), the spool carried as its
  # current equivalent in mA. With the spool in metres (ksv = 0.03 mm/mA) the paper's 50 and 85 rad/s
  # operating points (Figs. 7-9) are out of reach; with mA the model gives 36 rad/s at 3 mA and
  # 92 rad/s at 8 mA (Rpl = 5e9) and 54 rad/s at 8 mA (Rpl = 6e10).
  kf_m3_s_per_mA_sqrtPa: 1.04e-8
  ksv_mm_per_mA: 0.03              # sec. 5.2; reported spool travel only
  # Spool dynamics (eq. 3.3): the paper gives no numbers. CHOSEN from the valve class (Dowty 4551,
  # a two-stage valve of about 100 Hz): wn = 2 pi 100 rad/s, zeta = 0.7. A 63 % spool rise in about
  # 2.5 ms fits inside the 0.01 s start time of Fig. 14 without dead band.
  spool_wn_rad_s: 628.3185307179587
  spool_zeta: 0.7
  rated_current_mA: 15.0           # CHOSEN: the command is clipped here (amplifier limit)
  Psupl_Pa: 1.0e7                  # 100 bar supply (sec. 4)
  Ptank_Pa: 0.0                    # Ps = 0 (eq. 3.2)
  # Boost pressure Pbp: not given. CHOSEN 10 bar, a usual charge pressure. It shifts Ppp only: the
  # pump torque Dp (Ppp - Pbp) = Dp^2 Rpl w at steady state does not depend on it.
  Pbp_Pa: 1.0e6
  Rlkg_Nsm5: 1.5e12                # external leakage (sec. 5.1)
  Ripl_Nsm5: 3.2e12                # cross-port leakage (sec. 5.1)
  Rl_Nms_rad: 0.01146              # viscous friction (eq. 5.1)
  Tst_Nm: 2.5                      # Coulomb/stiction torque (eq. 5.1)
  friction_v_reg_rad_s: 0.05       # CHOSEN: tanh regularisation of Tst at zero speed
  J_kgm2: .nan                     # sec. 5.2
  Dm_m3_rad: 1.68e-6               # sec. 5.2
  Dp_m3_rad: 1.68e-6
  Kpm_Nm5: 1.0e14                  # sec. 5.2
  Kpp_Nm5: 1.0e14
  orifice_dp_lam_Pa: 1.0e4         # CHOSEN: laminar region of the orifices below 0.1 bar
  p_cavitation_Pa: 5.0e4           # CHOSEN: stiffness collapses below about 0.5 bar gauge
  # Optional effects, off by default (config switches):
  dead_band_enabled: false         # valve dead band vdb (sec. 5.3.5: 0.001 A = 1 mA)
  dead_band_mA: 1.0
  load_valve_nonlinear: false      # non-linear loading-valve characteristic at low flow (sec. 5.2)
  load_valve_crack_Pa: 5.0e5

solver:
  frame_s: 0.001                   # 1 kHz frame
  substeps: 2                      # ROS34PW2 sub-steps per frame (tests/test_solver.py checks 1 %)
  jacobian: per_substep            # re-linearise every sub-step: a dead band opening mid-frame stays accurate

initial:
  valve_current_mA: 3.0
  load_resistance_Nsm5: 5.0e9

# CAN side of the plant loop (hil-plant run; hil_plant/runtime/settings.py). The CLI's --interface,
# --channel, --bitrate and --rx-timeout-cycles override these.
bus:
  interface: virtual               # the quick start: python-can's in-process virtual bus
  channel: hil_plant               # with another --interface the default is that interface's (vcan0)
  bitrate: 500000                  # the DBC's Baudrate
  # HstValveCmd cycles (1 ms) without a valid command before the safe state: 3 ms.
  rx_timeout_cycles: 3
  safe_values:
    valve_current_mA: 0.0          # spool centred: no flow, the motor coasts down against the load
  # Canonical name -> DBC signal (dbc/hil_plant.dbc); the same as hil_plant.bus.plant_maps' default.
  signals:
    commands:
      valve_current_mA: HstValveCmd.ValveCurrent
      load_resistance_Nsm5: HstLoadSetpoint.LoadResistance
      bench_command: PlantControl.Command
      fault_id: FaultTrigger.FaultId
      fault_on: FaultTrigger.FaultOn
      fault_value: FaultTrigger.FaultValue
    readings:
      speed_rad_s: HstFeedbackFast.Speed
      p_motor_in_bar: HstFeedbackFast.PMotorIn
      p_motor_out_bar: HstFeedbackFast.PMotorOut
      angle_rad: {signal: HstFeedbackSlow.ShaftAngle, wrap_period: 6.283185307179586}
      spool_pos_mA: HstFeedbackSlow.SpoolPos
      p_pump_bar: HstFeedbackSlow.PPump
      flow_in_lpm: HstFlows.FlowIn
      flow_out_lpm: HstFlows.FlowOut
      torque_load_Nm: HstFlows.TorqueLoad
      plant_state: PlantStatus.State
      rx_timeout: PlantStatus.RxTimeout
      overrun_count: PlantStatus.OverrunCount
      active_faults: PlantStatus.ActiveFaults
    setpoints:
      speed_setpoint_rad_s: HstSetpoint.SpeedSetpoint
