# Acceptance plan: closed-loop position control of the FESTO TP511 cylinder (Hancu, Maties, Balan
# 2005): the Fig. 6 situation, a 20 mm position step (10 % of the stroke) out and back, at load
# masses of 1, 10 and 20 kg. The paper shows one PID tuning degrading as the mass grows (the oil
# column's stiffness against a heavier load): the limits hold a controller to a response that stays
# usable at 20 kg.
#
#   hil-plant accept configs/acceptance/cylinder_position.yaml --controller reference --report out/cyl
#
# Limits against the reference PID (hil_plant.controllers: Kp 5 %/mm, Ki 2, Kd 0.05) in simulated
# time: about twice its times and errors. What it scored:
#
#   1 kg    rise 0.07 / 0.09 s, overshoot 1.4 / 0.6 %, 2 % settling 0.11 / 0.15 s, error 0.23 mm,
#           IAE 0.90 / 0.95 mm s
#   10 kg   rise 0.05 / 0.08 s, overshoot 8.6 / 1.9 %, error after 2 s 0.49 / 0.20 mm, IAE 2.0 mm s
#   20 kg   rise 0.04 / 0.08 s, overshoot 7.9 / 5.2 %, error after 2 s 0.42 / 0.06 mm, IAE 1.9 mm s
#
# At 10 and 20 kg the extension overshoots and then hunts within about +-1 mm (the seals' Coulomb
# friction against the integral: stick-slip), so it never stays inside a 5 % band: that is the
# paper's degradation with mass, and the heavy steps are judged by overshoot, steady-state error
# and IAE rather than by a settling time. A 20x proportional gain fails overshoot, settling,
# steady-state error and IAE at every mass. The chamber pressures reach about 75 bar when the
# 20 kg mass is stopped (above the 60 bar relief, which guards the supply only): the limit is
# 100 bar.
name: cylinder_position
description: Hancu 2005 Fig. 6 position steps 100 <-> 120 mm at 1, 10 and 20 kg
config: cylinder
signal: position_mm
initial:
  setpoint: 100.0                # mm, mid-stroke
  load_mass_kg: 1.0
  load_force_N: 0.0
settle_s: 0.5
criteria:
  pressure_limit_bar: {max: 100.0}
  no_rx_timeout: true
steps:
  - name: 1 kg, step 100 -> 120 mm
    duration_s: 1.0
    setpoint: 120.0
    criteria: &light
      rise_time_s: 0.15
      overshoot_pct: 5.0
      settling_time_s: {max: 0.3, band_pct: 2}
      steady_state_error: {max: 0.5, window_s: 0.2}
      iae: 1.5
  - name: 1 kg, step 120 -> 100 mm
    duration_s: 1.0
    setpoint: 100.0
    criteria: *light
  - name: load mass to 10 kg
    duration_s: 0.5
    load: {load_mass_kg: 10.0}
    criteria:
      max_deviation: 0.5
  - name: 10 kg, step 100 -> 120 mm
    duration_s: 2.0
    setpoint: 120.0
    criteria: &heavy
      rise_time_s: 0.15
      overshoot_pct: 15.0
      steady_state_error: {max: 1.0, window_s: 0.2}
      iae: 3.0
  - name: 10 kg, step 120 -> 100 mm
    duration_s: 2.0
    setpoint: 100.0
    criteria: *heavy
  - name: load mass to 20 kg
    duration_s: 0.5
    load: {load_mass_kg: 20.0}
    criteria:
      max_deviation: 0.5
  - name: 20 kg, step 100 -> 120 mm
    duration_s: 2.0
    setpoint: 120.0
    criteria: *heavy
  - name: 20 kg, step 120 -> 100 mm
    duration_s: 2.0
    setpoint: 100.0
    criteria: *heavy
