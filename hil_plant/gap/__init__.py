"""Sim-to-real gap diagnosis: where a model disagrees with recorded runs, which unmodelled effect
causes it, and how far the gap shrinks once that effect is added.

``hil_plant.gap.diagnosis`` runs the stages, a module each: ``start`` (what is compared, the
held-out data and the fit windows of ``windows``), ``refit`` (the nominal re-fit and its
``baseline``), ``localise``, ``screening`` (the library scored by ``screen``), ``fits`` and
``pairs`` (fitted by ``fit``, fanned out to processes or Dask by ``fanout``), ``conclusion`` (the
ranking and verdict of ``rank``); the result is ``result.Diagnosis``, written as JSON by
``serialise`` and as a report by ``report``, its one story by ``story``. The effects are modules of
``hil_plant.effects`` (physics, forms, declarations), seen by the diagnosis through
``hil_plant.gap.effects`` (their ids and fit parameters); the blind benchmark is
``hil_plant.bench.gap_cases``.
"""
