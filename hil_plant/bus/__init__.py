"""hil_plant.bus: DBC <-> canonical signals, E2E protection, and opening a CAN bus.

Knows nothing of hydraulics: it moves named numbers in and out of frames as the DBC says.

======================  ==========================================================================
module                  idea
======================  ==========================================================================
``dbc``                 load a DBC once (strict); cycle times, plant scope, bus load
``e2e``                 CRC-8/SAE-J1850 and the alive counter (the exact algorithm is there)
``signal_map``          canonical name -> ``Message.Signal``, validated against the DBC
``plant_maps``          every rig's default map: its own signals and the shared status and bench ones
``packing``             raw values <-> payload bytes, compiled per message
``codec``               ``PlantCodec`` / ``ControllerCodec``: values <-> ``can.Message``, counters
``schedule``            which messages are due in each loop frame, by ``GenMsgCycleTime``
``open_bus``            a python-can bus from config or CLI values, failures as ``BusError``
======================  ==========================================================================
"""

from hil_plant.bus.codec import CodecCounters, ControllerCodec, FrameCodec, PlantCodec
from hil_plant.bus.dbc import BusLoad, Dbc, MessageLoad, bus_load, frame_bits, load_dbc
from hil_plant.bus.open_bus import BusConfig, open_bus
from hil_plant.bus.plant_maps import default_signal_map, default_signal_map_config
from hil_plant.bus.schedule import TxSchedule
from hil_plant.bus.signal_map import E2EConfig, SignalMap, SignalRef

__all__ = [
    "BusConfig",
    "BusLoad",
    "CodecCounters",
    "ControllerCodec",
    "Dbc",
    "E2EConfig",
    "FrameCodec",
    "MessageLoad",
    "PlantCodec",
    "SignalMap",
    "SignalRef",
    "TxSchedule",
    "bus_load",
    "default_signal_map",
    "default_signal_map_config",
    "frame_bits",
    "load_dbc",
    "open_bus",
]
