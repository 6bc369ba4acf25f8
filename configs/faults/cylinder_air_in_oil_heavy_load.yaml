# Cylinder (FESTO TP511): air entrained in the oil drops the effective bulk modulus to 3 % while
# the load mass goes from the bench's 1 kg to 50 kg (Hancu 2005: oscillation grows with the load
# mass through the oil's elasticity). The reference position loop, tuned at 1 kg, loses its
# damping: a setpoint step from the bench then rings and overshoots instead of settling.
#
#   hil-plant run cylinder --simulated-time --duration 2 --faults configs/faults/cylinder_air_in_oil_heavy_load.yaml
description: bulk modulus to 3 % (ramp 0.2 s) and a 50 kg load from t = 0.5 s
faults:
  - id: air_in_oil
    kind: air_in_oil
    target: bulk_modulus_Pa
    factor: 0.03
    at_s: 0.5
    ramp_s: 0.2
  - id: heavy_load
    kind: load_change
    target: load_mass_kg        # overrides the bench's LoadMass command
    value: 50.0
    at_s: 0.5
