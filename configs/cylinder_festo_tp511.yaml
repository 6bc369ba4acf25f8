# Plant cylinder: FESTO TP511 rig, MOOG DDV633 4/3 critical-centre valve -> differential cylinder.
# Source: Hancu, Maties, Balan (2005), COMEC 2005, Brasov. SI units, the unit in the key. Values the
# paper gives carry its section; values it leaves open are marked CHOSEN with the reason.
plant: cylinder
description: Hancu 2005 FESTO TP511 hydraulic servo (Figs. 5-6)

params:
  # DDV633 spool (sec. 3): first order. 70 Hz at -3 dB for +-10 % signals gives tau = 1/(2 pi 70).
  valve_tau_s: 2.3e-3
  # Rated flow: not given. CHOSEN 10 l/min at 35 bar per land, a mid-size variant of the series.
  valve_rated_flow_m3_s: 1.6666666666666666e-4
  valve_rated_dp_Pa: 3.5e6
  valve_null_leak_m3_s_Pa: 1.0e-13 # CHOSEN: laminar null leakage per path of the critical centre
  A1_m2: 2.0e-4                    # 200 mm^2 (sec. 5)
  A2_m2: 7.8e-5                    # 78 mm^2
  stroke_m: 0.2                    # 200 mm
  V01_m3: 8.0e-5                   # 80e-6 m^3 line and dead volumes
  V02_m3: 8.0e-5
  bulk_modulus_Pa: 1.5e9
  K1_m3_s_Pa: 0.0                  # K1 ~ 0 (sec. 5)
  supply_volume_m3: 1.0e-4         # CHOSEN: 0.1 l of hose between pump and valve
  pump_flow_m3_s: 6.333333333333333e-5   # QS = 3.8 l/min
  relief_crack_Pa: 5.7e6           # CHOSEN: cracks at 57 bar, full pump flow at pmax = 60 bar
  relief_override_Pa: 3.0e5
  p_tank_Pa: 0.0
  coulomb_N: 15.0                  # CHOSEN: Fc of a 16 mm bore cylinder's seals (eq. 13 gives the form)
  viscous_Ns_m: 150.0              # CHOSEN: c
  friction_v_reg_m_s: 5.0e-3       # CHOSEN: tanh regularisation of Fc (the paper's dither smooths it)
  end_stop_stiffness_N_m: 1.0e7    # CHOSEN: stiff spring-damper end stops
  end_stop_damping_Ns_m: 2.0e4
  end_stop_width_m: 1.0e-4
  orifice_dp_lam_Pa: 1.0e4
  p_cavitation_Pa: 5.0e4
  initial_position_m: 0.1          # mid-stroke
  # Built-in PID position loop (Fig. 6), off by default; gains CHOSEN (the paper gives none)
  pid_enabled: false
  pid_kp_pct_per_mm: 4.0
  pid_ki_pct_per_mm_s: 10.0
  pid_kd_pct_s_per_mm: 0.05
  pid_deriv_tau_s: 2.0e-3
  pid_tracking_s: 0.05

solver:
  frame_s: 0.001
  substeps: 3
  jacobian: per_substep

initial:
  valve_cmd_pct: 0.0
  load_mass_kg: 1.0
  load_force_N: 0.0
  position_setpoint_mm: 100.0

# CAN side of the plant loop (hil-plant run; hil_plant/runtime/settings.py). The CLI's --interface,
# --channel, --bitrate and --rx-timeout-cycles override these.
bus:
  interface: virtual               # python-can's in-process virtual bus
  channel: hil_plant               # with another --interface the default is that interface's (vcan0)
  bitrate: 500000                  # the DBC's Baudrate
  # CylValveCmd cycles (1 ms) without a valid command before the safe state: 3 ms.
  rx_timeout_cycles: 3
  safe_values:
    valve_cmd_pct: 0.0             # critical centre: both ports closed, the piston holds position
  # Canonical name -> DBC signal (dbc/hil_plant.dbc); the same as hil_plant.bus.plant_maps' default.
  signals:
    commands:
      valve_cmd_pct: CylValveCmd.SpoolCmd
      load_mass_kg: CylLoadSetpoint.LoadMass
      load_force_N: CylLoadSetpoint.LoadForce
      bench_command: PlantControl.Command
      fault_id: FaultTrigger.FaultId
      fault_on: FaultTrigger.FaultOn
      fault_value: FaultTrigger.FaultValue
    readings:
      position_mm: CylFeedbackFast.Position
      p_a_bar: CylFeedbackFast.PA
      p_b_bar: CylFeedbackFast.PB
      velocity_mm_s: CylFeedbackSlow.Velocity
      spool_pos_pct: CylFeedbackSlow.SpoolPos
      p_supply_bar: CylFeedbackSlow.PSupply
      plant_state: PlantStatus.State
      rx_timeout: PlantStatus.RxTimeout
      overrun_count: PlantStatus.OverrunCount
      active_faults: PlantStatus.ActiveFaults
    setpoints:
      position_setpoint_mm: CylSetpoint.PositionSetpoint
