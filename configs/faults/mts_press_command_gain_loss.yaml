# MTS press: the displacement command reaches the press's loop scaled by 0.7 from t = 0.5 s (the
# command input's span drifted, a failing D/A converter of the press's controller). The press runs
# to 70 % of the commanded displacement; the reference controller's outer PI raises its command
# until the displacement is back: at a 1 mm setpoint it dips to 0.84 mm 30 ms after the fault and is
# back within 0.02 mm after 0.13 s, with the command 1/0.7 times its value before.
#
#   hil-plant run mts_press --simulated-time --duration 1.5 --faults configs/faults/mts_press_command_gain_loss.yaml
description: displacement command to the press scaled by 0.7 from t = 0.5 s, permanent
faults:
  - id: command_gain_loss
    kind: gain_loss
    target: position_cmd_mm
    factor: 0.7
    at_s: 0.5
