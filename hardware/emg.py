"""Surface EMG over Lab Streaming Layer, for active training's intention (``docs/active.md``).

A stream of type ``EMG`` (by default), one channel per electrode pair, in volts or any
unit (the pipeline works in multiples of the rest baseline), at a regular rate of at
least 1000 Hz. :func:`find_emg_stream` checks a stream before a session stores anything;
:class:`LslEmgSource` reads it in the loop's process. The numerics are
:mod:`pamcore.emg`'s.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hardware.takes import SourceError, lsl_to_perf_counter_s, open_lsl_inlet, resolve_lsl_stream
from pamcore.emg import EmgSettings, check_stream
from pamcore.exceptions import ParameterError
from pamcore.model import FloatArray


class EmgStreamError(SourceError):
    """The EMG stream is not one the pipeline can use; :attr:`field` names what is wrong
    (``name``, ``channels``, ``rate_hz``), for a 4xx that says so."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message)
        self.field = field


@dataclass(frozen=True)
class EmgSourceSpec:
    """Which stream, its expected channel count, and the pipeline's settings (picklable)."""

    name: str | None = None
    stream_type: str | None = "EMG"
    channels: int = 1
    settings: EmgSettings = field(default_factory=EmgSettings)
    timeout_s: float = 2.0
    silence_s: float = 2.0
    """No sample for this long: the stream has stopped (the session pauses, vented). A
    shorter gap only delays an intention: at 0.5 s a loaded machine's scheduling paused a
    benchmark's session that was streaming all along."""


def find_emg_stream(spec: EmgSourceSpec) -> Any:
    """The stream's ``pylsl.StreamInfo``, checked for channel count, format and rate.

    Raises:
        EmgStreamError: none or several found, text, wrong channel count or rate.
    """
    import pylsl  # type: ignore[import-untyped]  # noqa: PLC0415

    try:
        info = resolve_lsl_stream(
            name=spec.name, stream_type=spec.stream_type, timeout_s=spec.timeout_s
        )
    except ParameterError as exc:
        raise EmgStreamError("name" if exc.field == "name" else "stream_type", str(exc)) from None
    except SourceError as exc:
        raise EmgStreamError("name", str(exc)) from None
    if info.channel_format() == pylsl.cf_string:
        raise EmgStreamError("stream_type", f"LSL stream {info.name()!r} carries text, not EMG")
    try:
        check_stream(info.nominal_srate(), info.channel_count(), spec.channels, spec.settings)
    except ParameterError as exc:
        raise EmgStreamError(exc.field, f"LSL stream {info.name()!r}: {exc.problem}") from None
    return info


class LslEmgSource:
    """An open EMG inlet: :meth:`pull` gives what arrived, timestamps on
    ``time.perf_counter()``'s clock (as :class:`~hardware.takes.LslAngleSource`'s)."""

    def __init__(self, spec: EmgSourceSpec, buffer_s: int = 10) -> None:
        info = find_emg_stream(spec)
        self.stream_name: str = info.name()
        self.rate_hz: float = info.nominal_srate()
        self.channels: int = info.channel_count()
        self._inlet: Any
        self._inlet, self.clock_offset_s = open_lsl_inlet(info, buffer_s, spec.timeout_s)
        self._to_perf_s = lsl_to_perf_counter_s()

    def pull(self) -> tuple[FloatArray, FloatArray]:
        """Times ``(n,)`` s and samples ``(n, channels)`` since the last pull; never blocks.

        Raises:
            SourceError: the stream is closed or lost.
        """
        if self._inlet is None:
            raise SourceError(f"EMG stream {self.stream_name!r} is closed")
        try:
            values, stamps = self._inlet.pull_chunk(timeout=0.0, max_samples=8192, as_numpy=True)
            if len(stamps) == 0:
                return np.zeros(0), np.zeros((0, self.channels))
            self.clock_offset_s = self._inlet.time_correction(timeout=0.0)
        except RuntimeError as exc:
            raise SourceError(f"EMG stream {self.stream_name!r} is lost: {exc}") from None
        t = np.asarray(stamps, dtype=np.float64) + self.clock_offset_s + self._to_perf_s
        return t, np.asarray(values, dtype=np.float64).reshape(-1, self.channels)

    def close(self) -> None:
        inlet, self._inlet = getattr(self, "_inlet", None), None
        if inlet is not None:
            inlet.close_stream()
