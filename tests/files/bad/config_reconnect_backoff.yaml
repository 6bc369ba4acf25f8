# Broken on purpose: bus.reconnect's longest wait is shorter than its first
plant: hst
bus:
  on_loss: reconnect
  reconnect:
    initial_backoff_s: 2.0
    max_backoff_s: 0.5
