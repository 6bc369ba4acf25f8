# Acceptance plan: closed-loop speed control of the hst plant (Dasgupta, Watton, Pan 2006) through
# the situations of the paper: load-resistance (Rpl) steps up and down, a square-wave setpoint (the
# paper's 3-8 mA current square wave, here as 40/80 rad/s speeds) and a ramp, plus a load step that
# drives the valve into saturation and back (an integrator that winds up shows there).
#
#   hil-plant accept configs/acceptance/hst_speed.yaml --controller reference --report out/hst
#   hil-plant accept configs/acceptance/hst_speed.yaml --interface socketcan --channel can0
#
# How the limits were chosen. The reference PI (hil_plant.controllers, Kp 0.2 mA/(rad/s), Ki 4)
# scored as below in simulated time; each limit sits at about twice (times) or several times
# (errors) its value, so a good controller passes with margin, and below what a controller with a
# real defect reaches (hil_plant.acceptance.testing_controllers: a 20x gain limit-cycles by several
# rad/s and pumps the motor outlet pressure to 245 bar on the ramp; a PI without anti-windup
# surges by 64 rad/s after the saturation and is back in the band only after 0.51 s):
#
#   step 50 -> 70 rad/s       rise 0.04 s, overshoot 0.9 %, 2 % settling 0.07 s, IAE 0.52 rad,
#                             ISE 6.4 rad^2/s
#   step 70 -> 50 rad/s       rise 0.06 s, overshoot 0 %,   2 % settling 0.17 s, IAE 0.48 rad
#   Rpl 7.5e9 -> 6e10         back within 2 % (1 rad/s) in 0.19 s, largest dip 5.1 rad/s
#   Rpl 6e10 -> 7.5e9         back within 2 % in 0.16 s, largest rise 7.4 rad/s
#   square 40/80 rad/s        worst edge: rise 0.05 s, overshoot 8.2 % (the 40 -> 80 edges),
#                             5 % settling 0.15 s
#   ramp 80 -> 40 in 1 s      largest lag 2.4 rad/s, IAE 0.96 rad, motor outlet peak 43 bar
#   after saturation          valve at its 15 mA limit for 1 s (68 of 85 rad/s); when the load
#                             goes back the speed surges by 17.7 rad/s before the PI takes it
#                             back (the valve is still wide open): within 2 % after 0.22 s
# The plan runs on the bench config (configs/hst_bench.yaml): the paper's rig with the cross-port
# relief valves a real drive carries, set at 120 bar. Every pressure is watched over the whole run:
# the supply side (p_motor_in_bar, p_pump_bar) below the 100 bar supply (peak 96 bar), and the motor
# outlet below 140 bar, the reliefs' setting with their override at full flow. The outlet is the
# return side only while the motor is driven: when the controller brakes, the spool passes through
# its closed centre (critically lapped, 100 Hz) while the shaft still turns, and the motor pumps its
# outlet volume up at about Kpm Dm w = 130 bar per ms until the reliefs open (peak 126 bar with the
# reference PI). On the paper's config, without reliefs, the same controller pumps it to 417 bar on
# the square wave's 80 -> 40 edge: the model's physics, with nothing to cap it.
name: hst_speed
description: Dasgupta 2006 situations under closed-loop speed control (Rpl steps, square wave, ramp)
config: ../hst_bench.yaml
signal: speed_rad_s
initial:
  setpoint: 50.0                 # rad/s
  load_resistance_Nsm5: 7.5e9    # the paper's first Rpl step starts here
settle_s: 1.0
criteria:                        # over every step together
  pressure_limit_bar: {max: 99.0, signals: [p_motor_in_bar, p_pump_bar]}
  peak_pressure_bar: {max: 140.0, signals: [p_motor_out_bar]}
  no_rx_timeout: true
steps:
  - name: speed step 50 -> 70 rad/s
    duration_s: 1.0
    setpoint: 70.0
    criteria:
      rise_time_s: 0.12
      overshoot_pct: 5.0
      settling_time_s: {max: 0.35, band_pct: 2}
      steady_state_error: {max: 0.3, window_s: 0.2}
      iae: 1.5
      ise: 15.0
  - name: speed step 70 -> 50 rad/s
    duration_s: 1.0
    setpoint: 50.0
    criteria:
      rise_time_s: 0.15
      overshoot_pct: 5.0
      settling_time_s: {max: 0.4, band_pct: 2}
      steady_state_error: {max: 0.3, window_s: 0.2}
      iae: 1.5
  - name: Rpl step up 7.5e9 -> 6e10 at 50 rad/s
    duration_s: 1.0
    load: {load_resistance_Nsm5: 6.0e10}
    criteria:
      recovery_time_s: {max: 0.4, band_pct: 2}
      max_deviation: 10.0
      steady_state_error: {max: 0.3, window_s: 0.2}
      peak_pressure_bar: {max: 98.0, signals: [p_motor_in_bar, p_pump_bar]}
  - name: Rpl step down 6e10 -> 7.5e9 at 50 rad/s
    duration_s: 1.0
    load: {load_resistance_Nsm5: 7.5e9}
    criteria:
      recovery_time_s: {max: 0.4, band_pct: 2}
      max_deviation: 12.0
      steady_state_error: {max: 0.3, window_s: 0.2}
  - name: square wave 40/80 rad/s, period 1 s
    duration_s: 2.0
    setpoint: {square: {low: 40.0, high: 80.0, period_s: 1.0, first: low}}
    criteria:
      rise_time_s: 0.15
      overshoot_pct: 15.0
      settling_time_s: {max: 0.3, band_pct: 5}
      steady_state_error: {max: 0.4, window_s: 0.1}
  - name: ramp 80 -> 40 rad/s in 1 s, then hold
    duration_s: 1.5
    setpoint: {ramp: {to: 40.0, over_s: 1.0}}
    criteria:
      max_deviation: 4.0
      steady_state_error: {max: 0.3, window_s: 0.2}
      iae: 2.5
      peak_pressure_bar: {max: 80.0, signals: [p_motor_out_bar]}
  - name: setpoint 85 rad/s
    duration_s: 0.8
    setpoint: 85.0
    criteria:
      settling_time_s: {max: 0.5, band_pct: 2}
  - name: Rpl up to 6e10 at 85 rad/s (valve saturates)
    duration_s: 1.0
    load: {load_resistance_Nsm5: 6.0e10}
    criteria:
      peak_pressure_bar: {max: 98.0}
  - name: Rpl back to 7.5e9 (recovery from saturation)
    duration_s: 1.2
    load: {load_resistance_Nsm5: 7.5e9}
    criteria:
      max_deviation: 30.0
      recovery_time_s: {max: 0.45, band_pct: 2}
      steady_state_error: {max: 0.3, window_s: 0.2}
