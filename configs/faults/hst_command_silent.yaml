# The controller's valve command falls silent for 0.2 s at t = 1 s (a broken connector, a crashed
# task). After three missed command cycles the plant's RX supervision puts the valve in its safe
# state (0 mA, PlantStatus State Safe, RxTimeout 1); when the frames come back the plant runs again
# and the controller recovers the 50 rad/s.
#
#   hil-plant run hst --simulated-time --duration 3 --faults configs/faults/hst_command_silent.yaml
description: HstValveCmd lost on the way to the plant for 0.2 s
faults:
  - id: command_silent
    kind: silent
    target: HstValveCmd
    at_s: 1.0
    duration_s: 0.2
