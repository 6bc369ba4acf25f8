"""Sim-to-real gap diagnosis: where a model disagrees with recorded runs, which unmodelled effect
causes it, and how far the gap shrinks once that effect is added.

localise -> screen -> fit -> rank -> report (``hil_plant.gap.diagnosis`` runs the stages); the
effect library is ``hil_plant.gap.effects`` (ids, parameters) with its physical forms in
``hil_plant.models.effects``; the blind benchmark is ``hil_plant.bench.gap_cases``.
"""
