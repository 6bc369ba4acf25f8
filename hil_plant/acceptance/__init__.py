"""hil_plant.acceptance: controller acceptance tests with verdicts, reports and a pytest plugin.

A plan (``configs/acceptance/*.yaml``) is a sequence of steps (setpoint steps, square waves and
ramps sent to the controller on the setpoint message; load changes; fault scripts; waits), each
with criteria; ``hil-plant accept PLAN`` runs it against a controller and judges every criterion.

======================  ==========================================================================
module                  idea
======================  ==========================================================================
``metrics``             response metrics of sampled signals (rise, overshoot, settling, IAE, ...)
``plan``                the plan format, its checks and the criteria it may state
``session``             ``HilSession``: plant loop + controller + test bench + recording
``runner``              runs a plan on a session and judges every criterion
``report``              junit.xml, report.md, report.html with plots, results.json, trace.csv
``progress``            the progress bar of a long plan
``pytest_plugin``       the ``hil`` fixture (entry point ``pytest11``)
``testing_controllers`` deliberately bad controllers the plans must catch
======================  ==========================================================================

Nothing is imported here, so that the pytest plugin, loaded by every pytest run, costs nothing.
"""
