# Cylinder (FESTO TP511): the constant-flow pump delivers only 30 % of its 3.8 l/min from t = 0.5 s
# (worn pump, slipping coupling). The supply pressure collapses whenever the piston moves fast and
# a setpoint step takes about twice as long.
#
#   hil-plant run cylinder --simulated-time --duration 2 --faults configs/faults/cylinder_weak_pump.yaml
description: pump flow to 30 % from t = 0.5 s, permanent
faults:
  - id: weak_pump
    kind: supply_drop
    target: pump_flow_m3_s
    factor: 0.3
    at_s: 0.5
