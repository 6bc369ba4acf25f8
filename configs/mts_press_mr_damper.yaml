# Plant mts_press: an MTS uniaxial servo-hydraulic press under closed-loop displacement control pushing
# an MR damper (data/mts_mr_damper, measured 2022-06-29; hil_plant.models.press_plant).
# The nominal model: the press's closed loop from commanded to measured displacement, and the damper as
# a linear viscous load F = c v + k x + f0 with v from the model's own displacement state. CALIBRATED on
# the 0 A run (the damper nearly passive): the loop on the displacement alone (1.01 % NRMSE there), then
# c, k, f0 on the force with the loop held (8.5 % NRMSE: even at 0 A the damper is not quite viscous).
# Reproduce: hil_plant.gap.calibrate.calibrate_press("data/mts_mr_damper/chirp_0A.csv.gz").
plant: mts_press
description: MTS press in displacement control pushing an MR damper (linear viscous load, 0 A calibration)

params:
  loop_gain_1_s: 39.6877           # closed-loop bandwidth K: about 6.3 Hz from command to displacement
  loop_lag_s: 0.00371821           # valve and actuator lag tau (the data's ~4 ms beyond a first-order lag)
  command_gain: 1.00212            # displacement per commanded displacement at low frequency
  position_offset_mm: -0.0617742   # zero of the recorded displacement against the command's
  damping_Ns_m: 4551.41            # c: 4.55 N per mm/s at 0 A
  stiffness_N_m: 16940.5           # k: the damper's accumulator spring, 17 N/mm
  preload_N: -245.626              # f0: accumulator preload and load-cell zero
  # Not identifiable from the 0 A run: how strongly an extra load force slows the loop (the diagnosis
  # fits it with the load friction). CHOSEN 1e6 N s/m: 1 kN of extra force costs 1 mm/s.
  velocity_stiffness_Ns_m: 1.0e6
  # The effects of the gap library (hil_plant.rigs.mts_press.effects: load_friction,
  # friction_stiction, valve_dynamics) are not attached: `effects:` attaches them, a fault script's
  # `kind: effect` switches them on, and `hil-plant diagnose` fits them.

solver:
  frame_s: 0.001                   # the data's 1 kHz
  substeps: 1                      # a linear 2-state loop: one ROS34PW2 step per millisecond is exact enough

initial:
  position_cmd_mm: 0.0

bus:
  interface: virtual               # python-can's in-process virtual bus
  channel: hil_plant               # with another --interface the default is that interface's (vcan0)
  bitrate: 500000                  # the DBC's Baudrate
  # MtsPositionCmd cycles (1 ms) without a valid command before the safe state: 3 ms.
  rx_timeout_cycles: 3
  safe_values:
    position_cmd_mm: 0.0           # the press's own loop drives the actuator back to its zero
  # Canonical name -> DBC signal (dbc/hil_plant.dbc); the same as the rig's default
  # (hil_plant.rigs.mts_press) plus the status and test-bench signals every rig shares.
  signals:
    commands:
      position_cmd_mm: MtsPositionCmd.PositionCmd
      bench_command: PlantControl.Command
      fault_id: FaultTrigger.FaultId
      fault_on: FaultTrigger.FaultOn
      fault_value: FaultTrigger.FaultValue
    readings:
      position_mm: MtsFeedbackFast.Position
      force_N: MtsFeedbackFast.Force
      plant_state: PlantStatus.State
      rx_timeout: PlantStatus.RxTimeout
      overrun_count: PlantStatus.OverrunCount
      active_faults: PlantStatus.ActiveFaults
    setpoints:
      position_setpoint_mm: MtsSetpoint.PositionSetpoint
