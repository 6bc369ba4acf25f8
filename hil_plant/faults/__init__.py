"""hil_plant.faults: the fault library and the script language that schedules it.

A fault script (YAML, ``hil_plant.faults.script``) lists entries: a ``kind`` from the library, its
``target`` and parameters, a trigger (a time, a condition on the plant's signals, another entry, or
the test bench's FaultTrigger frame) and an end. ``load_fault_script(path, config)`` gives the
``FrameHooks`` that ``hil-plant run --faults F`` hands to the plant loop; ``hil-plant simulate
--faults F`` runs the same hooks frame by frame without a bus.

======================  ==========================================================================
module                  idea
======================  ==========================================================================
``script``              the YAML format and its checks: ``FaultScript``
``expressions``         the safe condition grammar of ``when`` and ``until``
``registry``            ``KINDS``: kind name -> (module, class), imported lazily
``base``                ``FaultKind``, targets, parameters, the frame a kind acts in
``sensors``             readings: bias, gain, drift, noise, stuck, dropout, quantisation,
                        out_of_range
``actuator``            commands: valve_stuck, gain_loss, dead_band, slow_spool, drive_noise
``plant``               parameters at run time: leakage, supply_drop, air_in_oil, friction,
                        load_change, relief_drift, param
``bus``                 frames: drop, silent, delay, reorder, corrupt, counter_freeze,
                        counter_jump, wrong_checksum, dlc, babble
``injector``            ``FaultInjector``: the schedule and the ``FrameHooks`` of the loop;
                        ``load_fault_script`` / ``parse_fault_script``: a script to its injector
``batch``               the frame-by-frame batch run behind ``hil-plant simulate --faults``
======================  ==========================================================================
"""

from hil_plant.faults.injector import FaultInjector, load_fault_script, parse_fault_script
from hil_plant.faults.registry import KINDS, get_kind
from hil_plant.faults.script import FaultEntry, FaultScript

__all__ = [
    "KINDS",
    "FaultEntry",
    "FaultInjector",
    "FaultScript",
    "get_kind",
    "load_fault_script",
    "parse_fault_script",
]
