"""hil_plant: a real-time hardware-in-the-loop plant emulator for hydraulic servo drives.

A controller under test sends valve commands over CAN; hil_plant integrates a physical model of the
drive at a fixed rate and answers with pressures, speed and position, framed as a DBC file says.

Layers, dependencies pointing one way::

    models  <-  solver  <-  runtime  ->  bus
                  ^            ^
          faults, acceptance, gap (on top)
"""

__version__ = "0.1.0"
