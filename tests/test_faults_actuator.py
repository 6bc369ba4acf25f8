"""Actuator faults change the command they target (or the valve's own parameter) and nothing else:
by hand through the hooks, and in the plant loop with the reference controller."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_faults_support import FRAME_S, HandFrame, drive, injector, plant_config, run_loop

from hil_plant.errors import ConfigError
from hil_plant.faults import parse_fault_script
from hil_plant.faults.batch import simulate_with_faults
from hil_plant.rigs.cylinder.equations import CylinderParams
from hil_plant.rigs.hst.equations import HstParams

VALVE = "valve_current_mA"
LOAD = "load_resistance_Nsm5"
WINDOW = {"at_s": 0.02, "duration_s": 0.02}  # frames 20..39
ACTIVE = slice(20, 40)


def commanded(k: int) -> dict[str, float]:
    """A valve command that changes every frame, and a constant load."""
    return {VALVE: 2.0 + 0.1 * k, LOAD: 5.0e9}


def run(entry: dict[str, object], frames: int = 60, seed: int = 0) -> list[HandFrame]:
    return drive(injector(entry, seed=seed), frames, commands=commanded)


def applied(result: list[HandFrame], name: str = VALVE) -> np.ndarray:
    return np.array([frame.commands[name] for frame in result])


def given(frames: int) -> np.ndarray:
    return np.array([commanded(k)[VALVE] for k in range(frames)])


def assert_only_valve_changed(result: list[HandFrame]) -> None:
    assert all(frame.commands[LOAD] == 5.0e9 for frame in result)
    assert all(frame.params is None or frame.params is plant_config().params for frame in result)


def test_valve_stuck_holds_the_command_applied_before() -> None:
    result = run({"kind": "valve_stuck", "target": VALVE, **WINDOW})
    values = applied(result)
    assert np.all(values[ACTIVE] == given(60)[19])
    np.testing.assert_array_equal(values[40:], given(60)[40:])
    assert_only_valve_changed(result)
    at_value = applied(run({"kind": "valve_stuck", "target": VALVE, "value": 7.5, **WINDOW}))
    assert np.all(at_value[ACTIVE] == 7.5)


def test_gain_loss_scales_the_command_and_ramps() -> None:
    result = run({"kind": "gain_loss", "target": VALVE, "factor": 0.6, **WINDOW})
    np.testing.assert_allclose(applied(result)[ACTIVE], 0.6 * given(60)[ACTIVE])
    assert_only_valve_changed(result)
    ramped = applied(run({"kind": "gain_loss", "target": VALVE, "factor": 0.0, "at_s": 0.02, "ramp_s": 0.01}))
    np.testing.assert_allclose(ramped[20:31] / given(60)[20:31], 1.0 - np.arange(11) / 10, atol=1e-9)


def test_dead_band_on_the_command_zeroes_small_commands_and_shifts_large_ones() -> None:
    sweep = [-3.0, -1.5, -0.5, 0.0, 0.5, 1.5, 3.0]

    def commands(k: int) -> dict[str, float]:
        return {VALVE: sweep[k % len(sweep)], LOAD: 5.0e9}

    result = drive(
        injector({"kind": "dead_band", "target": VALVE, "width": 1.0, "at_s": 0.0}), 7, commands=commands
    )
    assert applied(result).tolist() == [-2.0, -0.5, 0.0, 0.0, 0.0, 0.5, 2.0]
    # on a command it is the drive's dead band: no effect is attached to the rig's equations
    assert injector({"kind": "dead_band", "target": VALVE, "width": 1.0, "at_s": 0.0}).config.effects == ()


def test_dead_band_on_the_hst_parameter_is_the_valve_dead_band_effects_lap() -> None:
    hooks = injector({"kind": "dead_band", "target": "dead_band_mA", "width": 0.4, **WINDOW})
    # the alias attaches the rig library's effect; the config given is left bare
    assert hooks.config.effects == ("valve_dead_band",)
    assert plant_config().effects == ()
    result = drive(hooks, 60, commands=commanded)
    base = hooks.config.params
    assert isinstance(base, HstParams) and not base.dead_band_enabled
    for frame in result[20:40]:
        faulted = frame.params
        assert faulted is not None and faulted.gap_dead_band_mA == pytest.approx(0.4)  # type: ignore[attr-defined]
        # the rig's own dead band is left as the config has it: the effect's lap is the fault
        assert dataclasses.replace(faulted, gap_dead_band_mA=0.0) == base  # type: ignore[call-arg]
    assert result[45].params is base  # back to the config's set when it ends
    np.testing.assert_array_equal(applied(result), given(60))  # the command itself is untouched


def _dead_band_run(plant_entry: dict[str, object], own_dead_band: bool) -> np.ndarray:
    """The hst's rows through a current that sweeps the spool across its lap, with one entry."""
    config = plant_config()
    if own_dead_band:
        config = config.with_params({"dead_band_enabled": True, "dead_band_mA": 0.0}, "test")
    hooks = parse_fault_script({"faults": [plant_entry]}, config, "test.yaml")
    t_s = np.arange(600) * FRAME_S
    inputs = np.column_stack([1.5 * np.sin(2.0 * np.pi * 4.0 * t_s), np.full(t_s.size, 5.0e9)])
    result = simulate_with_faults(hooks.config, inputs, hooks)
    assert result.complete
    return result.rows[:, :-1]  # without the active_faults column


def test_the_dead_band_alias_moves_the_plant_as_the_rigs_own_dead_band_of_that_width() -> None:
    ramp = {"at_s": 0.1, "ramp_s": 0.1, "duration_s": 0.3}
    alias = _dead_band_run({"kind": "dead_band", "target": "dead_band_mA", "width": 0.8, **ramp}, False)
    # the rig's own lap, switched on at zero width and widened by a parameter change
    own = _dead_band_run({"kind": "param", "target": "dead_band_mA", "value": 0.8, **ramp}, True)
    np.testing.assert_array_equal(alias, own)
    clean = _dead_band_run({"kind": "param", "target": "dead_band_mA", "value": 0.0, **ramp}, False)
    speed = plant_config().model.output_names.index("speed_rad_s") + 3  # after time_s and two inputs
    np.testing.assert_array_equal(alias[:100], clean[:100])
    assert np.abs(alias[200:400, speed] - clean[200:400, speed]).max() > 1.0  # the lap shows


@pytest.mark.parametrize(
    ("width", "message"),
    [
        (-1.0, "width: -1 is outside [0, inf]"),
        # the effect's physical range: a lap wider than the rated current never opens the valve
        (
            20.0,
            "target: at full magnitude gap_dead_band_mA 20.0 is outside the physical range [0, 15]",
        ),
    ],
)
def test_a_dead_band_the_valve_cannot_have_is_refused_with_the_entry_and_key(
    width: float, message: str
) -> None:
    with pytest.raises(ConfigError) as err:
        injector({"kind": "dead_band", "target": "dead_band_mA", "width": width, "at_s": 0.0})
    assert str(err.value).startswith(f"test.yaml: faults[0]: {message}")


def test_slow_spool_on_the_command_is_a_first_order_lag() -> None:
    def step(k: int) -> dict[str, float]:
        return {VALVE: 0.0 if k < 10 else 10.0, LOAD: 5.0e9}

    tau_s = 0.005
    result = drive(
        injector({"kind": "slow_spool", "target": VALVE, "tau_s": tau_s, "at_s": 0.0}), 40, commands=step
    )
    values = applied(result)
    assert np.all(values[:10] == 0.0)
    # backward Euler: y_n = 10 (1 - a^(n+1)), a = tau / (tau + dt)
    a = tau_s / (tau_s + FRAME_S)
    np.testing.assert_allclose(values[10:], 10.0 * (1.0 - a ** (np.arange(30) + 1)), rtol=1e-12)


def test_slow_spool_on_a_spool_parameter_scales_its_bandwidth() -> None:
    hst = run({"kind": "slow_spool", "target": "spool_wn_rad_s", "bandwidth_factor": 0.25, **WINDOW})
    base = plant_config().params
    faulted = hst[30].params
    assert isinstance(faulted, HstParams) and isinstance(base, HstParams)
    assert faulted.spool_wn_rad_s == pytest.approx(0.25 * base.spool_wn_rad_s)
    assert dataclasses.replace(faulted, spool_wn_rad_s=base.spool_wn_rad_s) == base
    cylinder = drive(
        injector(
            {"kind": "slow_spool", "target": "valve_tau_s", "bandwidth_factor": 0.5, "at_s": 0.0},
            plant="cylinder",
        ),
        3,
        plant="cylinder",
    )
    cylinder_base = plant_config("cylinder").params
    assert isinstance(cylinder_base, CylinderParams)
    slow = cylinder[1].params
    assert isinstance(slow, CylinderParams)
    assert slow.valve_tau_s == pytest.approx(2.0 * cylinder_base.valve_tau_s)


def test_drive_noise_is_seeded_with_its_std() -> None:
    entry = {"kind": "drive_noise", "target": VALVE, "std": 0.2, "at_s": 0.0}
    noise = applied(drive(injector(entry, seed=5), 2000, commands=commanded)) - given(2000)
    again = applied(drive(injector(entry, seed=5), 2000, commands=commanded)) - given(2000)
    np.testing.assert_array_equal(noise, again)
    assert noise.std() == pytest.approx(0.2, rel=0.1)
    assert_only_valve_changed(drive(injector(entry, seed=5), 50, commands=commanded))


# ---------------------------------------------------------------------------------- in the loop


def test_in_the_loop_a_stuck_valve_ignores_the_controller_and_slows_the_motor() -> None:
    window = {"at_s": 0.5, "duration_s": 0.3}
    clean = run_loop(None, 1.2)
    faulted = run_loop(injector({"kind": "valve_stuck", "target": VALVE, "value": 2.0, **window}), 1.2)
    decoded = np.array(faulted.column("commands_in", VALVE))
    used = np.array(faulted.column("commands_out", VALVE))
    assert np.all(used[500:800] == 2.0)
    assert not np.all(decoded[500:800] == 2.0)  # the controller asks for more as the motor slows
    np.testing.assert_array_equal(used[:500], decoded[:500])
    np.testing.assert_array_equal(used[800:], decoded[800:])
    assert all(frame.commands_out[LOAD] == frame.commands_in[LOAD] for frame in faulted.frames)
    # What the step applied is what the loop reports, and the motor slows below the setpoint.
    assert faulted.rig.loop.commands[VALVE] == used[-1]
    speed = np.array(faulted.column("readings_in", "speed_rad_s"))
    assert speed[799] < 40.0 < np.array(clean.column("readings_in", "speed_rad_s"))[799]
    assert abs(speed[-1] - 50.0) < 2.0  # the controller gets the motor back afterwards
