"""Campaigns: one controller, plan or log over many points of a rig's tolerance band, on Dask.

A campaign spec (YAML, ``hil_plant.campaign.spec``) names a rig and config, the axes (parameter
grids, Latin-hypercube or Monte Carlo draws, fault scripts, controllers, acceptance plans or
scenarios or logs) and what each point produces (acceptance verdicts and metrics, simulate readings
summarised, or a diagnosis of a log). The modules, one idea each::

    distributions  named distributions of a drawn variable (uniform, loguniform, normal, ...)
    spec           reading and checking a spec: every error names the file and the key path
    expand         the spec's points, reproducible from its seed and each point's index
    point          what one point does, on a worker: run, judge, summarise (``run_point``)
    engine         Dask: an embedded LocalCluster or an existing scheduler; retries, streaming
    store          the output folder: one JSON per finished point, resume, results.parquet/CSV
    report         report.html: pass/fail over the axes, the worst points first
    run            the whole campaign, as ``hil-plant campaign`` runs it
"""
