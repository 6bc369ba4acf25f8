"""Sensor faults: a reading goes wrong between the plant and the codec (``on_readings``).

The plant's state is untouched; only what the controller is told changes. Every kind keeps the
value finite: a reading beyond its DBC range is clamped (and counted) by the codec, never NaN.

==============  =============================================  =====================================
kind            parameters                                     what is sent
==============  =============================================  =====================================
bias            offset (reading unit)                          value + level * offset
gain            factor                                         value * (1 + (factor - 1) * level)
drift           rate_per_s, [max_offset]                       value + rate * time active (capped)
noise           std (reading unit)                             value + N(0, level * std), seeded
stuck           [value]                                        value, or the last value sent
dropout         [probability = 1]                              the last value sent, on that share
                                                               of frames
quantisation    step (reading unit)                            value rounded to a multiple of step
out_of_range    [mode = clamp | raw_max], [side = high | low]  clamp: a finite value one span beyond
                                                               the DBC range on ``side`` (the codec
                                                               clamps and counts it); raw_max: the
                                                               bit field's largest raw value in the
                                                               frame (0x7FFF for a signed 16-bit
                                                               signal), CRC valid, so only the
                                                               receiver's range check fails
==============  =============================================  =====================================

``level`` is the ramp (``ramp_s``) from 0 to 1; kinds without a ramp ignore it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import can

from hil_plant.bus.e2e import e2e_crc
from hil_plant.bus.packing import Packer, compile_packer
from hil_plant.faults.base import (
    HOOK_READINGS,
    HOOK_TX,
    BuildContext,
    EntrySection,
    FaultFrame,
    FaultKind,
    HoldingKind,
    NoiseKind,
    Param,
    Target,
    walked,
)

__all__ = ["Bias", "Drift", "Dropout", "Gain", "Noise", "OutOfRange", "Quantisation", "Stuck"]


class SensorKind(FaultKind):
    """A fault on one reading, applied in ``on_readings``."""

    FAMILY = "sensor"

    @classmethod
    def hooks_for(cls, target: Target) -> frozenset[str]:
        return frozenset({HOOK_READINGS})

    @classmethod
    def resolve_target(cls, text: str, ctx: BuildContext) -> Target:
        return ctx.reading(text)

    def apply_readings(self, readings: dict[str, float], frame: FaultFrame) -> None:
        self.change_signal(readings, frame, self.sensed)

    def sensed(self, value: float, frame: FaultFrame) -> float:
        """What the faulty sensor reports for the true ``value``."""
        return value


class Bias(SensorKind):
    NAME = "bias"
    SUMMARY = "constant offset on a reading"
    PARAMS: ClassVar[dict[str, Param]] = {"offset": Param(required=True, help="in the reading's unit")}
    RAMPABLE = True
    BENCH_PARAM = "offset"

    def sensed(self, value: float, frame: FaultFrame) -> float:
        return value + self.values["offset"] * frame.level


class Gain(SensorKind):
    NAME = "gain"
    SUMMARY = "scale error of a reading"
    PARAMS: ClassVar[dict[str, Param]] = {"factor": Param(required=True, low=-1.0e6, high=1.0e6)}
    RAMPABLE = True
    BENCH_PARAM = "factor"

    def sensed(self, value: float, frame: FaultFrame) -> float:
        return value * (1.0 + (self.values["factor"] - 1.0) * frame.level)


class Drift(SensorKind):
    NAME = "drift"
    SUMMARY = "offset growing at a rate while active"
    PARAMS: ClassVar[dict[str, Param]] = {
        "rate_per_s": Param(required=True, help="reading unit per second"),
        "max_offset": Param(low=0.0, low_inclusive=False, help="largest offset, in the reading's unit"),
    }
    BENCH_PARAM = "rate_per_s"

    def sensed(self, value: float, frame: FaultFrame) -> float:
        return value + walked(self.values["rate_per_s"], frame.elapsed_s, self.values.get("max_offset"))


class Noise(NoiseKind, SensorKind):
    NAME = "noise"
    SUMMARY = "white Gaussian noise, from the script's seed"
    PARAMS: ClassVar[dict[str, Param]] = {"std": Param(required=True, low=0.0, help="standard deviation")}

    def sensed(self, value: float, frame: FaultFrame) -> float:
        return self.noisy(value, frame)


class Stuck(HoldingKind, SensorKind):
    NAME = "stuck"
    SUMMARY = "reading frozen at a value, or at the last value sent"
    PARAMS: ClassVar[dict[str, Param]] = {"value": Param(help="default: the last value sent")}

    def previous(self, frame: FaultFrame) -> Mapping[str, float]:
        return frame.last_readings

    def reset(self) -> None:
        # After a bench reset the sensor freezes at the first value it sees again.
        if "value" not in self.values:
            self._held = None

    def sensed(self, value: float, frame: FaultFrame) -> float:
        # active from the very first frame, nothing was sent before: the first true value is held
        return self.held(value, frame)


class Dropout(SensorKind):
    NAME = "dropout"
    SUMMARY = "on a share of frames the reading repeats the last value sent"
    PARAMS: ClassVar[dict[str, Param]] = {"probability": Param(default=1.0, low=0.0, high=1.0)}
    BENCH_PARAM = "probability"

    def sensed(self, value: float, frame: FaultFrame) -> float:
        probability = self.values["probability"]
        if probability < 1.0 and frame.rng.random() >= probability:
            return value
        last = frame.last_readings.get(self.name)
        return float(last) if last is not None else value


class Quantisation(SensorKind):
    NAME = "quantisation"
    SUMMARY = "reading rounded to a coarse step (a low-resolution sensor)"
    PARAMS: ClassVar[dict[str, Param]] = {
        "step": Param(required=True, low=0.0, low_inclusive=False, help="in the reading's unit")
    }
    BENCH_PARAM = "step"

    def sensed(self, value: float, frame: FaultFrame) -> float:
        step = self.values["step"]
        return math.floor(value / step + 0.5) * step


class OutOfRange(SensorKind):
    """An invalid reading: beyond the DBC range (clamped by the codec) or the raw all-ones value."""

    NAME = "out_of_range"
    SUMMARY = "a value beyond the signal's DBC range, or its maximum raw value"
    EXTRA_KEYS: ClassVar[frozenset[str]] = frozenset({"mode", "side"})
    MODES: ClassVar[tuple[str, ...]] = ("clamp", "raw_max")
    SIDES: ClassVar[tuple[str, ...]] = ("high", "low")

    def __init__(
        self, target: Target, values: dict[str, float], entry: EntrySection, ctx: BuildContext
    ) -> None:
        super().__init__(target, values, entry, ctx)
        self.mode = entry.string("mode", "clamp", choices=self.MODES)
        self.side = entry.string("side", "high", choices=self.SIDES)
        try:
            ref = ctx.signal_ref(self.name)
        except Exception as err:  # the bus section may be broken: say so at load
            raise entry.error("target", f"needs the config's DBC signal map: {err}") from None
        if ref is None:
            raise entry.error(
                "target", f"{self.name} is not sent on the bus (no DBC signal in the signal map)"
            )
        span = ref.maximum - ref.minimum
        # One span beyond the limit: finite, far enough that no rounding lands it back inside.
        self.beyond_value = ref.maximum + span if self.side == "high" else ref.minimum - span
        self.dbc_name = ref.dbc_name
        if self.mode == "raw_max":
            message = ctx.signal_map.dbc.message(ref.message_name)
            signal = message.get_signal_by_name(ref.signal_name)
            layout = ctx.signal_map.e2e_layouts[ref.message_name]
            self._packer: Packer = compile_packer(message)
            self._position = [s.name for s in message.signals].index(ref.signal_name)
            self._frame_id = int(message.frame_id)
            self._extended = bool(message.is_extended_frame)
            self._crc_index = layout.crc_byte_index
            self._data_id = layout.data_id
            # The largest raw value the bit field holds (0x7FFF for a signed 16-bit signal): the
            # "signal not available" pattern of many ECUs, and outside every range the DBC gives.
            self._raw: int | float
            if signal.is_float:
                self._raw = 3.4028234663852886e38
            elif signal.is_signed:
                self._raw = 2 ** (signal.length - 1) - 1
            else:
                self._raw = 2**signal.length - 1
            if not signal.is_float and ref.minimum <= self._raw * ref.scale + ref.offset <= ref.maximum:
                raise entry.error(
                    "mode", f"raw_max: the largest raw value of {self.dbc_name} is inside its DBC range"
                )
            self.hooks = frozenset({HOOK_TX})

    def describe(self) -> dict[str, Any]:
        return {"mode": self.mode, "side": self.side, "signal": self.dbc_name}

    def sensed(self, value: float, frame: FaultFrame) -> float:
        return self.beyond_value

    def apply_tx(self, frames: list[can.Message], frame: FaultFrame) -> list[can.Message]:
        out = frames
        for position, message in enumerate(frames):
            if message.arbitration_id != self._frame_id or message.is_extended_id != self._extended:
                continue
            raw = self._packer.unpack(bytes(message.data))
            raw[self._position] = self._raw
            data = self._packer.pack(raw)
            if self._crc_index is not None:
                data[self._crc_index] = e2e_crc(data, self._crc_index, self._data_id)
            if out is frames:
                out = list(frames)
            out[position] = can.Message(
                timestamp=message.timestamp,
                arbitration_id=message.arbitration_id,
                is_extended_id=message.is_extended_id,
                dlc=message.dlc,
                data=data,
                is_rx=message.is_rx,
            )
            self.affected += 1
        return out
