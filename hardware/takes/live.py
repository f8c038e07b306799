"""Live sources of the healthy hand's angles behind one protocol (:class:`AngleSource`:
``pull()`` and ``close()``): a Lab Streaming Layer stream (:class:`LslAngleSource`) and a
second glove worn on the healthy hand, read only (:class:`GloveAngleSource`)."""

from __future__ import annotations

import math
import time
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np

from hardware.driver import GloveDriver
from hardware.errors import HardwareError
from pamcore.exceptions import ParameterError
from pamcore.mirror import (
    MARKERS_PER_HAND,
    PAPER_MARKERS,
    MarkerSet,
    bending_angles_from_points,
)
from pamcore.model import FloatArray
from pamcore.parameters import N_FINGERS

LSL_ANGLE_CHANNELS = N_FINGERS
LSL_MARKER_CHANNELS = 3 * MARKERS_PER_HAND

Sample = tuple[float, FloatArray]
"""``(timestamp_s, angles_rad (5,))``: timestamp on ``time.perf_counter()``'s clock."""


class SourceError(HardwareError):
    """A live angle source cannot be used: not found, the wrong layout, or lost."""


@runtime_checkable
class AngleSource(Protocol):
    """A live source of the healthy hand's angles."""

    def pull(self) -> list[Sample]:
        """Every sample that arrived since the last pull, oldest first; never blocks.

        Each is ``(timestamp_s, angles_rad (5,))``, the timestamp on
        ``time.perf_counter()``'s clock, NaN for a finger that could not be measured.

        Raises:
            SourceError: the source is lost.
        """
        ...

    def close(self) -> None:
        """Release the source. Safe to call twice."""
        ...


def lsl_to_perf_counter_s() -> float:
    """``time.perf_counter() - pylsl.local_clock()``, measured in the tightest of 9 brackets.

    On Linux both read CLOCK_MONOTONIC and this is ~1 µs; measuring it keeps
    timestamps right where the two clocks differ (other systems, other builds).
    """
    import pylsl  # type: ignore[import-untyped]  # noqa: PLC0415  (loads liblsl)

    best = (math.inf, 0.0)
    for _ in range(9):
        a = time.perf_counter()
        b = pylsl.local_clock()
        c = time.perf_counter()
        best = min(best, (c - a, 0.5 * (a + c) - b))
    return best[1]


def resolve_lsl_stream(
    *,
    name: str | None = None,
    stream_type: str | None = None,
    source_id: str | None = None,
    timeout_s: float = 2.0,
    unique_wait_s: float = 0.2,
) -> Any:
    """The one LSL stream with these properties (its ``pylsl.StreamInfo``).

    liblsl answers as soon as one stream matches; a second one with the same name (the
    other hand?) may answer a moment later, so this waits ``unique_wait_s`` more for it
    and refuses if one does (a duplicate that starts later is not noticed).

    Raises:
        ParameterError: no property given, or one empty or with a quote.
        SourceError: none found within ``timeout_s``, or more than one.
    """
    import pylsl  # noqa: PLC0415

    props = {"name": name, "type": stream_type, "source_id": source_id}
    given = {k: v for k, v in props.items() if v is not None}
    if not given:
        raise ParameterError("name", "give the stream's name, stream_type or source_id")
    for k, v in given.items():
        if not v or "'" in v:
            raise ParameterError(k, f"must be a non-empty name without quotes, got {v!r}")
    what = " and ".join(f"{k} {v!r}" for k, v in given.items())

    def resolve(minimum: int, wait_s: float) -> list[Any]:
        if len(given) == 1:
            ((prop, value),) = given.items()
            return list(pylsl.resolve_byprop(prop, value, minimum=minimum, timeout=wait_s))
        predicate = " and ".join(f"{k}='{v}'" for k, v in given.items())
        return list(pylsl.resolve_bypred(predicate, minimum=minimum, timeout=wait_s))

    infos = resolve(1, timeout_s)
    if len(infos) == 1 and unique_wait_s > 0:
        infos = resolve(2, unique_wait_s) or infos
    if not infos:
        raise SourceError(f"no LSL stream with {what} found within {timeout_s:g} s")
    if len(infos) > 1:
        ids = ", ".join(repr(i.source_id() or i.hostname()) for i in infos)
        raise SourceError(
            f"{len(infos)} LSL streams match {what} ({ids}); give source_id to choose one"
        )
    return infos[0]


def open_lsl_inlet(info: Any, buffer_s: int, timeout_s: float) -> tuple[Any, float]:
    """An open inlet on the stream ``info`` and its clock offset to this machine, s.

    Raises:
        SourceError: the stream did not answer within ``timeout_s``.
    """
    import pylsl  # noqa: PLC0415

    inlet = pylsl.StreamInlet(info, max_buflen=buffer_s, recover=True)
    try:
        inlet.open_stream(timeout=timeout_s)
        return inlet, inlet.time_correction(timeout=timeout_s)
    except RuntimeError as exc:  # pylsl's TimeoutError and LostError
        inlet.close_stream()
        raise SourceError(
            f"LSL stream {info.name()!r} did not answer within {timeout_s:g} s: {exc}"
        ) from None


class LslAngleSource:
    """A Lab Streaming Layer inlet for the healthy hand (layouts in ``docs/mirror.md``).

    The stream is found by ``name``, ``stream_type`` and/or ``source_id`` within
    ``timeout_s``, and must be unique: after the first answer the source waits
    ``unique_wait_s`` more for a second stream that matches, and refuses if one
    does (a duplicate that starts later is not noticed). Its layout follows from
    its channel count:

    * 5 channels: bending angles, rad, in ``FINGERS`` order;
    * 48 channels: the 16 markers of ``marker_set`` in :attr:`MarkerSet.names`
      order, x, y, z each (any length unit; NaN = occluded), converted to angles
      by :func:`~pamcore.mirror.bending_angles_from_points` (no gap filling live:
      a finger with an occluded marker reads NaN for that sample).

    Any other count is refused at connection with :class:`SourceError`.

    Clocks: a sample's LSL timestamp is on the sender's ``local_clock()``;
    ``inlet.time_correction()`` (refreshed by liblsl in the background, read at
    every pull) maps it onto this machine's ``local_clock()``, and a measured
    constant maps that onto ``time.perf_counter()``. liblsl's own processing
    flags (clocksync, dejitter) are not used: the correction stays visible
    (:attr:`clock_offset_s`) and timestamps are not smoothed, so a stalled
    sender shows as old timestamps rather than being regressed away.
    """

    def __init__(
        self,
        *,
        name: str | None = None,
        stream_type: str | None = None,
        source_id: str | None = None,
        marker_set: MarkerSet = PAPER_MARKERS,
        timeout_s: float = 2.0,
        unique_wait_s: float = 0.2,
        buffer_s: int = 10,
    ) -> None:
        import pylsl  # noqa: PLC0415

        info = resolve_lsl_stream(
            name=name,
            stream_type=stream_type,
            source_id=source_id,
            timeout_s=timeout_s,
            unique_wait_s=unique_wait_s,
        )
        self.stream_name: str = info.name()
        self.channel_count: int = info.channel_count()
        self.nominal_rate_hz: float = info.nominal_srate()
        if info.channel_format() == pylsl.cf_string:
            raise SourceError(f"LSL stream {self.stream_name!r} carries text; expected numbers")
        self.kind: Literal["angles", "markers"]
        if self.channel_count == LSL_ANGLE_CHANNELS:
            self.kind = "angles"
        elif self.channel_count == LSL_MARKER_CHANNELS:
            self.kind = "markers"
        else:
            raise SourceError(
                f"LSL stream {self.stream_name!r} has {self.channel_count} channels; expected "
                f"{LSL_ANGLE_CHANNELS} (finger angles, rad) or {LSL_MARKER_CHANNELS} "
                f"({MARKERS_PER_HAND} markers × x, y, z)"
            )
        self.marker_set = marker_set
        self._inlet: Any
        self._inlet, self.clock_offset_s = open_lsl_inlet(info, buffer_s, timeout_s)
        self._to_perf_s = lsl_to_perf_counter_s()

    def pull(self) -> list[Sample]:
        if self._inlet is None:
            raise SourceError(f"LSL stream {self.stream_name!r} is closed")
        try:
            values, stamps = self._inlet.pull_chunk(timeout=0.0, max_samples=4096, as_numpy=True)
            if len(stamps) == 0:
                return []
            self.clock_offset_s = self._inlet.time_correction(timeout=0.0)
        except RuntimeError as exc:
            raise SourceError(f"LSL stream {self.stream_name!r} is lost: {exc}") from None
        x = np.asarray(values, dtype=np.float64)
        x[~np.isfinite(x)] = np.nan
        if self.kind == "markers":
            angles = bending_angles_from_points(x.reshape(-1, MARKERS_PER_HAND, 3))
        else:
            angles = x
        t = np.asarray(stamps, dtype=np.float64) + self.clock_offset_s + self._to_perf_s
        return [(float(ti), angles[k].copy()) for k, ti in enumerate(t)]

    def close(self) -> None:
        inlet, self._inlet = getattr(self, "_inlet", None), None
        if inlet is not None:
            inlet.close_stream()

    def __enter__(self) -> LslAngleSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class GloveAngleSource:
    """A second glove on the healthy hand, used for its flex sensors only.

    It reads frames and never commands a valve: it holds no safety supervisor
    and makes no :class:`~hardware.driver.SupervisedCommand`. It connects the
    driver if needed, and ``close()`` disconnects it (which vents: the safe
    state, and no pressure for the healthy hand's glove). A frame whose
    ``healthy`` flag is false reads NaN on every finger; timestamps are the
    driver's (``time.perf_counter()`` for the shipped drivers on a real clock).
    """

    def __init__(self, driver: GloveDriver) -> None:
        self._driver: GloveDriver | None = driver
        self.name = f"healthy-hand {driver.name}"
        self._last_sequence: int | None = None
        if not driver.is_connected:
            try:
                driver.connect()
            except HardwareError as exc:
                raise SourceError(f"{self.name}: {exc}") from exc

    def pull(self) -> list[Sample]:
        driver = self._driver
        if driver is None:
            raise SourceError(f"{self.name} is closed")
        try:
            frame = driver.read_frame()
        except HardwareError as exc:
            raise SourceError(f"{self.name}: {exc}") from exc
        if self._last_sequence is not None and frame.sequence <= self._last_sequence:
            return []
        self._last_sequence = frame.sequence
        angles = np.array(frame.angles_rad, dtype=np.float64)
        if not frame.healthy:
            angles[:] = np.nan
        return [(float(frame.timestamp_s), angles)]

    def close(self) -> None:
        driver, self._driver = self._driver, None
        if driver is not None:
            driver.disconnect()

    def __enter__(self) -> GloveAngleSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
