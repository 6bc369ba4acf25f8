# A babbling node (a second ECU flashed with the controller's ID) sends HstValveCmd at 2 kHz for
# 0.5 s from t = 1 s, with a valid CRC, its own alive counter and 0 mA. Its frames break the
# plant's E2E sequence (counter jumps, stale counters) and, whenever its counter happens to follow
# the last one accepted, its 0 mA wins: the motor slows to a stop while the controller's own frames
# are mostly rejected. Afterwards the controller's sequence is the only one again and it recovers.
#
#   hil-plant run hst --simulated-time --duration 3 --faults configs/faults/hst_babbling_node.yaml
description: a babbling node floods the valve command ID at 2 kHz with 0 mA for 0.5 s
faults:
  - id: babbler
    kind: babble
    target: HstValveCmd
    rate_hz: 2000
    values: {valve_current_mA: 0.0}
    at_s: 1.0
    duration_s: 0.5
