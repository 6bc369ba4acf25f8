"""The diagnosis's fourth stage: the screen's leaders fitted one by one, judged on held-out data.

Each of the ``Options.top_k`` most promising effects (``screening``) is fitted with the nominal
parameters free, from the baseline's values, each of its variants (which transducer) apart and the
better on held-out data kept. Two second tries follow, each kept only where it does better on
held-out data: a fit from the config's nominal values where the baseline's had drifted into the
effect's part (``Fits._from_config``), and the leaders' fits continued where their evaluation
budget stopped them (``Fits._continued``). Pairs of effects are fitted after (``pairs``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

from hil_plant.gap.effects import FitParam, PlantEffect
from hil_plant.gap.evaluate import Evaluator, Segment, Window
from hil_plant.gap.fanout import FitJobs, Job, fit_all
from hil_plant.gap.options import Options
from hil_plant.gap.rank import Entry, HeldOut, finish, held_out_score
from hil_plant.gap.regimes import BoolArray
from hil_plant.gap.screen import Candidate
from hil_plant.gap.screening import restricted, worth_fitting
from hil_plant.gap.start import config_values
from hil_plant.progress import Stage

#: How many of the leading single fits are continued past their budget, and how many times
#: (``Fits._continued``).
CONTINUE_LEADERS = 2
CONTINUE_ROUNDS = 2


@dataclass
class Fits:
    """The fits of the effects (singles, then pairs) on the fit windows, judged on held-out data."""

    evaluator: Evaluator
    windows: Sequence[Window]
    nominal_params: Sequence[FitParam]
    held_segments: Sequence[Segment]
    floors: dict[str, float]
    regimes: Sequence[dict[str, BoolArray]]
    options: Options
    held_nominal: HeldOut  # the baseline's held-out score, what every entry is judged against

    def stage(self, stage: str, jobs: Sequence[Job]) -> list[Entry]:
        """The fits of one stage, with its progress bar (``fanout``)."""
        context = FitJobs(
            self.evaluator,
            self.windows,
            self.nominal_params,
            self.held_segments,
            self.floors,
            self.regimes,
            self.options,
            tuple(jobs),
        )
        with Stage(stage, len(jobs), self.options.quiet) as bar:
            return fit_all(context, bar.advance)

    def finish(self, entry: Entry, params: Sequence[FitParam]) -> None:
        """An entry's standing against the baseline (``rank.finish``)."""
        options = self.options
        finish(
            entry,
            self.held_nominal,
            options.explained_share,
            params,
            options.min_closed_excess,
            options.no_gap_excess,
        )

    def singles(
        self, candidates: Sequence[Candidate], by_id: dict[str, PlantEffect], nominal_values: dict[str, float]
    ) -> list[Entry]:
        """The screen's leaders fitted one by one, each of its variants (which transducer) apart and the
        better on held-out data kept; ``by_id`` takes the effect as it was fitted."""
        chosen = worth_fitting(candidates)[: self.options.top_k]
        jobs: list[Job] = []
        for c in chosen:
            full = by_id[c.effect_id]
            by_id[c.effect_id] = restricted(full, c)
            jobs.append(([by_id[c.effect_id]], {**nominal_values, **c.start}))
            for only, start in c.variants:
                variant = dataclasses.replace(full, params=tuple(p for p in full.params if p.name in only))
                jobs.append(([variant], {**nominal_values, **start}))
        fitted = self.stage("fit", jobs)
        fitted = self._from_config(jobs, fitted)
        fitted = self._continued(jobs, fitted)
        best: dict[str, tuple[Entry, PlantEffect]] = {}
        for (job_effects, _), entry in zip(jobs, fitted, strict=True):
            held = best.get(entry.effects[0])
            if held is None or entry.held_out.gap < held[0].held_out.gap:
                best[entry.effects[0]] = (entry, job_effects[0])
        entries = []
        for effect_id, (entry, effect) in best.items():
            by_id[effect_id] = effect
            entries.append(entry)
        for entry in entries:
            self.finish(entry, by_id[entry.effects[0]].params)
        return entries

    def _from_config(self, jobs: Sequence[Job], fitted: Sequence[Entry]) -> list[Entry]:
        """Each fit again from the config's nominal values, where they do better on held-out data.

        A kept re-fit may have half-absorbed an effect in the nominal parameters (a seal's stiction
        as more Coulomb and less viscous friction); an effect's fit starts there and, beside the
        effect, the drift it no longer needs is a local minimum it seldom leaves. Where the effect's
        parameters with the config's nominal values do better on held-out data than the fit, the fit
        is run again from there, and the better of the two on held-out data stands."""
        config = config_values(self.nominal_params)
        again: list[int] = []
        for k, entry in enumerate(fitted):
            if all(entry.nominal.get(name, value) == value for name, value in config.items()):
                continue
            reset = held_out_score(
                self.evaluator, self.held_segments, {**entry.params, **config}, self.floors, self.regimes
            )
            if reset.gap < entry.held_out.gap:
                again.append(k)
        if not again:
            return list(fitted)
        refits = self.stage(
            "fit (config nominal)", [(jobs[k][0], {**config, **fitted[k].params}) for k in again]
        )
        chosen = list(fitted)
        for k, entry in zip(again, refits, strict=True):
            if entry.held_out.gap < chosen[k].held_out.gap:
                chosen[k] = entry
        return chosen

    def _continued(self, jobs: Sequence[Job], fitted: Sequence[Entry]) -> list[Entry]:
        """The leading fits continued where their budget stopped them.

        A fit has ``max_nfev`` evaluations, which most fits spend before any tolerance stops them.
        The ``CONTINUE_LEADERS`` effects with the lowest held-out gaps, where their fit ran out of
        budget, are fitted again from where they stopped (with a fresh trust region), up to
        ``CONTINUE_ROUNDS`` times; the continued fit stands where it does better on held-out data.
        A magnitude that the evaluations had not yet carried to the rig's (an air fraction still far
        below the oil's) gets there this way. Only the leaders: the others seldom decide the
        verdict, and each continued fit costs a fit."""
        chosen = list(fitted)
        done: set[int] = set()
        for _ in range(CONTINUE_ROUNDS):
            leaders: list[int] = []
            for k in sorted(range(len(chosen)), key=lambda k: chosen[k].held_out.gap):
                if all(chosen[k].effects != chosen[j].effects for j in leaders):
                    leaders.append(k)
            again = [k for k in leaders[:CONTINUE_LEADERS] if chosen[k].fit_budget_spent and k not in done]
            if not again:
                break
            starts = [(jobs[k][0], {**chosen[k].nominal, **chosen[k].params}) for k in again]
            for k, entry in zip(again, self.stage("fit (continued)", starts), strict=True):
                if entry.held_out.gap < chosen[k].held_out.gap:
                    # the cost the fit started from is the first fit's
                    chosen[k] = dataclasses.replace(entry, fit_start_cost=chosen[k].fit_start_cost)
                else:
                    done.add(k)
        return chosen
