"""The baseline every effect is judged against: the nominal re-fit, where it earns its place.

The nominal drift parameters (``GapPlant.nominal``) are re-fitted on the fit windows. A re-fit that
took up part of a model-form error in one regime can make the held-out data worse (a pump's
displacement and viscous friction moved to fit its reverse rotation against a loading valve cost
torque and pump pressure everywhere else). So the re-fit is judged
on the held-out data, signal by signal, before it becomes the baseline::

    grown_s = gap_s(candidate) - gap_s(config)      held-out NRMSE
    refused when grown_s > floor_s for any signal    (the noise floor, ``metrics.noise_floor``)

The whole re-fit first; when it is refused, each moved parameter alone (kept when it grows no
signal beyond the noise and lowers the combined held-out gap), then those kept together, which must
pass again. Otherwise the config's values stand. Every parameter's move is reported with the
decision and why.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

from hil_plant.gap.evaluate import Evaluator, Segment
from hil_plant.gap.rank import HeldOut, held_out_score
from hil_plant.gap.regimes import BoolArray
from hil_plant.gap.serialise import derived, json_field


@dataclass
class Move:
    """One re-fitted parameter: where it went and whether the baseline keeps it."""

    name: str
    config: float
    fitted: float
    _moved_pct: None = field(
        default=None, init=False, repr=False, metadata=derived(lambda m: m.moved_pct, key="moved_pct")
    )
    kept: bool
    why: str
    # held-out NRMSE per signal with this parameter alone moved (empty when not tried alone)
    alone: dict[str, float] = field(default_factory=dict, metadata=json_field(key="held_out_alone"))

    @property
    def moved_pct(self) -> float:
        return 100.0 * (self.fitted - self.config) / self.config if self.config else 0.0


@dataclass
class Baseline:
    """The accepted nominal values and what the re-fit did on the held-out data."""

    values: dict[str, float]
    moves: list[Move]
    config: HeldOut  # the config's values
    refit: HeldOut  # every re-fitted value
    held: HeldOut  # the accepted values (the baseline)
    kept: str  # "all", "some", "none" (or "all" when nothing moved)


def grown(after: HeldOut, before: HeldOut, floors: Mapping[str, float]) -> dict[str, float]:
    """Signal -> how much its held-out gap grew, where it grew beyond its noise floor."""
    found = {}
    for s, gap in after.per_signal.items():
        growth = gap - before.per_signal[s]
        if not growth <= floors.get(s, 0.0):  # an infinite (diverged) gap grows too
            found[s] = growth
    return found


def _said(growth: Mapping[str, float], before: HeldOut, after: HeldOut) -> str:
    return ", ".join(
        f"{s} {100 * before.per_signal[s]:.2f} -> {100 * after.per_signal[s]:.2f} % NRMSE" for s in growth
    )


def held_out_scorer(
    evaluator: Evaluator,
    held_segments: Sequence[Segment],
    floors: Mapping[str, float],
    regimes: Sequence[dict[str, BoolArray]],
) -> Callable[[Mapping[str, float]], HeldOut]:
    """Values -> their held-out score (``rank.held_out_score``)."""
    return lambda values: held_out_score(evaluator, held_segments, values, floors, regimes)


def judge_refit(
    score: Callable[[Mapping[str, float]], HeldOut],
    config_values: Mapping[str, float],
    fitted: Mapping[str, float],
    floors: Mapping[str, float],
) -> Baseline:
    """The baseline (module docstring); ``score`` gives the held-out error of a set of values."""
    config = dict(config_values)
    held_config = score(config)
    moved = {k: v for k, v in fitted.items() if v != config.get(k)}
    everything = {**config, **fitted}
    held_refit = score(everything) if moved else held_config
    worse = grown(held_refit, held_config, floors)
    if not worse:
        moves = [
            Move(k, config[k], v, True, "the held-out error grows beyond the noise on no signal")
            for k, v in moved.items()
        ]
        return Baseline(everything, moves, held_config, held_refit, held_refit, "all")
    refused_all = (
        f"the whole re-fit grows the held-out error beyond the noise: {_said(worse, held_config, held_refit)}"
    )
    moves = []
    for name, value in moved.items():
        alone = score({**config, name: value})
        grew = grown(alone, held_config, floors)
        if grew:
            why = f"{refused_all}; alone it grows {_said(grew, held_config, alone)}"
            moves.append(Move(name, config[name], value, False, why, dict(alone.per_signal)))
        elif not alone.gap < held_config.gap:
            why = f"{refused_all}; alone it does not lower the combined held-out error"
            moves.append(Move(name, config[name], value, False, why, dict(alone.per_signal)))
        else:
            why = f"{refused_all}; alone it lowers the held-out error and grows none beyond the noise"
            moves.append(Move(name, config[name], value, True, why, dict(alone.per_signal)))
    kept = {m.name: m.fitted for m in moves if m.kept}
    if kept:
        together = {**config, **kept}
        held_kept = score(together)
        grew = grown(held_kept, held_config, floors)
        if not grew:
            return Baseline(together, moves, held_config, held_refit, held_kept, "some")
        for m in moves:
            if m.kept:
                m.kept = False
                m.why += f"; but together with the others kept it grows {_said(grew, held_config, held_kept)}"
    return Baseline(config, moves, held_config, held_refit, held_config, "none")
