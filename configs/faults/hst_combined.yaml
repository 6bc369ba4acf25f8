# A bad day on the hst rig, one fault after another (reference controller at 50 rad/s):
#
#   0.5 s   speed sensor noise (0.3 rad/s rms) for the rest of the run
#   1.0 s   half the valve command frames lost for 0.3 s, in bursts of two (E2E jumps, RX timeouts)
#   1.3 s   when the frame loss ends, the motor starts leaking (ramp 0.5 s)
#   1.8 s   0.3 s after the leak starts, the supply sags to 70 % for 0.6 s
#   any     FaultTrigger FaultId 9 from the test bench adds a pressure sensor bias; its FaultValue
#           is the bias in bar
#
# Each entry's bit shows in PlantStatus.ActiveFaults while it is active.
#
#   hil-plant run hst --simulated-time --duration 3 --faults configs/faults/hst_combined.yaml
description: sensor noise, lost commands, then a leak, then a supply sag; a bench-switched pressure bias
seed: 2024
faults:
  - id: speed_noise
    kind: noise
    target: speed_rad_s
    std: 0.3
    at_s: 0.5
  - id: command_loss
    kind: drop
    target: HstValveCmd
    probability: 0.5
    burst_frames: 2
    at_s: 1.0
    duration_s: 0.3
  - id: motor_leak
    kind: leakage
    target: Ripl_Nsm5
    leakage_factor: 20
    after: command_loss
    after_edge: end
    ramp_s: 0.5
  - id: supply_sag
    kind: supply_drop
    target: Psupl_Pa
    factor: 0.7
    after: motor_leak
    delay_s: 0.3
    duration_s: 0.6
    ramp_s: 0.1
  - id: pressure_bias
    kind: bias
    target: p_motor_in_bar
    offset: 5.0
    on_bench: 9
    bench_value: true
