"""hil_plant.bench: the benchmarks of ``hil-plant bench`` and the gap benchmark's truth simulator.

Nothing in the library imports this package: only ``hil-plant bench`` does, lazily
(``hil_plant.subcommands.bench``), and tests/test_imports.py keeps it so. The truth simulator lives
here rather than in ``hil_plant.gap`` because it must stay apart from the diagnosis it scores: if
the library's effect forms were run backwards to make the cases, the blind benchmark would measure
nothing.

======================  ==========================================================================
module                  idea
======================  ==========================================================================
``empty_loop``          the lateness of an empty deadline loop: the machine's own timer baseline
``loop``                ``hil-plant bench loop``: the plant loop against the empty loop, 1 and 2 kHz
``codec``               encode/decode timing of the codec per frame, next to cantools'
``solver``              ``hil-plant bench solver``: the fixed-step solver against scipy
``gap_truth``           the truth simulator: the hst rig written again, other effect formulations
``gap_cases``           the blind cases of the gap diagnosis and their scores
``gap``                 ``hil-plant bench gap``: runs the cases, prints the table and the figures
======================  ==========================================================================
"""
