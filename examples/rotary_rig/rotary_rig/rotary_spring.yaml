# Rig rotary (examples/rotary_rig): a 10 l/min servo-valve drives a 5 cm^3/rad vane rotary actuator
# against a 50 N m/rad torsion spring (rotary_rig.equations). The numbers are those of a small
# actuator test stand, chosen, not measured: each is stated with its reason.
plant: rotary
description: servo-valve -> vane rotary actuator -> torsion spring, 100 bar supply

params:
  valve_tau_s: 0.005               # a 30 Hz class servo-valve (63 % of a step in 5 ms)
  valve_flow_m3_s_sqrtPa: 8.9e-8   # 10 l/min at 35 bar per land
  valve_null_leak_m3_s_Pa: 1.0e-13 # the valve's null leakage, per path (P -> port, port -> T)
  supply_Pa: 1.0e7                 # 100 bar
  tank_Pa: 0.0
  displacement_m3_rad: 5.0e-6      # 5 cm^3/rad: 50 N m at 100 bar
  chamber_volume_m3: 5.0e-5        # 50 cm^3 per chamber, lines included
  bulk_modulus_Pa: 1.4e9           # mineral oil with a little air
  cross_leak_m3_s_Pa: 5.0e-13      # past the vane: 0.15 l/min at 50 bar
  inertia_kgm2: 0.01               # vane, shaft and the spring's hub
  spring_Nm_rad: 50.0              # full pressure holds about 57 degrees
  coulomb_Nm: 0.5                  # vane seal friction, 1 % of the stall torque
  viscous_Nms_rad: 0.05
  friction_v_reg_rad_s: 0.01       # the Coulomb term's regularisation, small against 1 rad/s

solver:
  frame_s: 0.001                   # 1 kHz
  substeps: 2

initial:
  valve_cmd_pct: 0.0

bus:
  interface: virtual
  channel: hil_plant
  bitrate: 500000
  rx_timeout_cycles: 3
  safe_values:
    valve_cmd_pct: 0.0             # spool centred: both chambers shut, the spring holds the shaft back
