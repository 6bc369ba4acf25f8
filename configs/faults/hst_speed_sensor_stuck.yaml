# The speed sensor freezes during the run-up to the setpoint (hst plant, reference controller at
# 50 rad/s): the controller keeps seeing 45 rad/s, its integral winds the valve current up to the
# rated 15 mA, and the real motor runs away to about 160 rad/s until the sensor recovers 1 s later.
#
#   hil-plant run hst --simulated-time --duration 3 --faults configs/faults/hst_speed_sensor_stuck.yaml
description: speed sensor stuck at its last value from the frame the speed passes 45 rad/s, for 1 s
faults:
  - id: speed_stuck
    kind: stuck                 # no value: the last value sent before the fault
    target: speed_rad_s
    when: "speed_rad_s > 45"
    duration_s: 1.0
