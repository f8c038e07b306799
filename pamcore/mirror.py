"""Mirror mode's numerics: the healthy hand's finger angles drive the affected hand.

Section 4.4 of the paper ("active grasping mode", Figures 19-21): a motion
capture system records the healthy hand (Section 3.3, Figure 11: one marker on
the wrist as origin, three on each finger at MCP, PIP and DIP), the markers are
converted into one bending angle per finger, and those trajectories become the
exoskeleton's desired angles on the affected hand.

The paper does not print its angle formula ("MATLAB was used to process the
coordinate changes of each marked point and convert them into joint angles"),
so this module defines one (:func:`bending_angles`, ``docs/mirror.md``), and
adds what a clinic needs around it: marker names from a file, gap filling with
a stated limit, causal smoothing with a stated delay, and a mapping of the
healthy hand's range onto the affected hand's measured range that never leaves
the latter.

Pure numerics: no I/O beyond reading a marker-set TOML file; nothing from
``hardware`` or ``backend``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, ValidationError, model_validator
from scipy.interpolate import CubicSpline

from pamcore.exceptions import ParameterError, require_finite_in_range
from pamcore.model import FloatArray
from pamcore.parameters import FINGERS, N_FINGERS
from pamcore.tomlfile import read_toml

Finger = Literal["thumb", "index", "middle", "ring", "little"]
Side = Literal["left", "right"]

JOINTS: tuple[str, str, str] = ("MCP", "PIP", "DIP")
"""The three markers per finger, proximal to distal (Figure 11)."""

MARKERS_PER_HAND = 1 + len(JOINTS) * N_FINGERS
"""16: the wrist and three per finger."""


# -- marker set ----------------------------------------------------------------


class MarkerSet(BaseModel):
    """Names of the markers on the healthy hand, as the capture system labels them.

    ``wrist`` is the origin marker; ``fingers`` gives each finger's three markers
    proximal to distal: on the MCP, PIP and DIP joints. For the thumb, whose
    joints are CMC, MCP and IP, the three markers are read the same way (the
    first on the proximal joint of the proximal phalanx): see ``docs/mirror.md``.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)

    wrist: str
    fingers: dict[Finger, tuple[str, str, str]]

    @model_validator(mode="after")
    def _complete_and_unique(self) -> MarkerSet:
        missing = [f for f in FINGERS if f not in self.fingers]
        if missing:
            raise ValueError(f"missing finger(s): {', '.join(missing)}")
        seen: dict[str, str] = {}
        for where, name in self.labelled():
            if not name.strip() or name != name.strip():
                raise ValueError(f"{where}: marker name {name!r} is empty or padded with spaces")
            if name in seen:
                raise ValueError(f"{where}: marker {name!r} is also {seen[name]}")
            seen[name] = where
        return self

    def labelled(self) -> list[tuple[str, str]]:
        """``(role, name)`` for every marker, in :attr:`names` order (role: "index PIP")."""
        out = [("wrist", self.wrist)]
        for finger in FINGERS:
            out += [(f"{finger} {j}", m) for j, m in zip(JOINTS, self.fingers[finger], strict=True)]  # type: ignore[index]
        return out

    @property
    def names(self) -> tuple[str, ...]:
        """The 16 marker names: wrist, then each finger's MCP, PIP, DIP in ``FINGERS`` order.

        This is the order of markers in an LSL marker stream and in the stacked
        ``(..., 16, 3)`` arrays of :func:`bending_angles_from_points`.
        """
        return tuple(name for _, name in self.labelled())

    def role(self, marker: str) -> str:
        """What a marker is, e.g. ``"index PIP"`` or ``"wrist"``.

        Raises:
            KeyError: if the marker is not in this set.
        """
        for where, name in self.labelled():
            if name == marker:
                return where
        raise KeyError(marker)

    def fingers_using(self, marker: str) -> tuple[str, ...]:
        """The fingers whose bending angle needs ``marker`` (all five for the wrist)."""
        if marker == self.wrist:
            return FINGERS
        return tuple(f for f in FINGERS if marker in self.fingers[f])  # type: ignore[index]

    @staticmethod
    def from_mapping(data: Mapping[str, Any], source: str = "<memory>") -> MarkerSet:
        """Validate a parsed marker-set table (``wrist = "..."``, ``[fingers]``).

        Raises:
            ParameterError: naming the field, e.g. ``marker_set.fingers.index``.
        """
        if not isinstance(data, Mapping):
            raise ParameterError("marker_set", f"{source}: must be a table")
        raw = dict(data)
        fingers = raw.get("fingers")
        if isinstance(fingers, Mapping):
            # TOML gives arrays as lists; the model wants tuples (strict mode).
            raw["fingers"] = {k: tuple(v) if isinstance(v, list) else v for k, v in fingers.items()}
        try:
            return MarkerSet.model_validate(raw)
        except ValidationError as exc:
            err = exc.errors()[0]
            parts = [str(x) for x in err["loc"] if x != "[key]"]
            in_finger = len(parts) >= 2 and parts[0] == "fingers" and parts[1] in FINGERS
            if in_finger:
                parts = parts[:2]  # an element of the triple: name the finger
            loc = ".".join(parts)
            field_name = f"marker_set.{loc}" if loc else "marker_set"
            msg = str(err["msg"]).removeprefix("Value error, ")
            if in_finger:
                got = raw["fingers"][parts[1]]
                msg = f"must be three marker names (MCP, PIP, DIP), got {got!r}"
            elif err["type"] == "extra_forbidden":
                allowed = ", ".join(FINGERS) if loc.startswith("fingers") else "wrist, fingers"
                msg = f"unknown field; allowed: {allowed}"
            elif err["type"] == "missing":
                msg = "missing field"
            elif err["type"] == "literal_error":
                msg = f"unknown finger; allowed: {', '.join(FINGERS)}"
            raise ParameterError(field_name, msg) from None

    @staticmethod
    def load(path: str | Path) -> MarkerSet:
        """Read a marker-set TOML file (layout in ``docs/mirror.md``)."""
        return MarkerSet.from_mapping(read_toml(path, "marker_set"), str(path))


PAPER_MARKERS = MarkerSet(
    wrist="WRIST",
    fingers={
        f: tuple(f"{f.upper()}_{j}" for j in JOINTS)  # type: ignore[misc]
        for f in FINGERS
    },
)
"""The paper's marker set (Figure 11) under pamdash's default names:
``WRIST``, ``THUMB_MCP``, ``THUMB_PIP``, ``THUMB_DIP``, ``INDEX_MCP``, ... ``LITTLE_DIP``."""


# -- bending angles ----------------------------------------------------------------


def _unsigned_angle(a: FloatArray, b: FloatArray) -> FloatArray:
    """Angle between vectors along the last axis, in [0, π]; NaN for a zero-length vector.

    atan2(|a × b|, a · b) stays accurate near 0 and π, where arccos of the
    normalised dot product loses half its digits.
    """
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    dot = np.einsum("...i,...i->...", a, b)
    with np.errstate(invalid="ignore"):
        out: FloatArray = np.arctan2(cross, dot)
        degenerate = (np.linalg.norm(a, axis=-1) == 0.0) | (np.linalg.norm(b, axis=-1) == 0.0)
    out[degenerate] = np.nan
    return out


def bending_angles_from_points(points: FloatArray) -> FloatArray:
    """Bending angles, rad, from markers stacked in :attr:`MarkerSet.names` order.

    Args:
        points: ``(..., 16, 3)``: wrist, then MCP, PIP, DIP of each finger, any
            length unit, any frame (the angles are invariant to rotation,
            translation, scale and mirroring).

    Returns:
        ``(..., 5)``: per finger, the MCP flexion (angle between wrist→MCP and
        MCP→PIP) plus the PIP flexion (angle between MCP→PIP and PIP→DIP). NaN
        where a needed marker is NaN or two consecutive markers coincide.
    """
    p = np.asarray(points, dtype=np.float64)
    if p.ndim < 2 or p.shape[-2:] != (MARKERS_PER_HAND, 3):
        raise ParameterError("points", f"must be (..., {MARKERS_PER_HAND}, 3), got {p.shape}")
    wrist = p[..., 0:1, :]  # (..., 1, 3), broadcast over fingers
    fingers = p[..., 1:, :].reshape(*p.shape[:-2], N_FINGERS, 3, 3)
    mcp, pip, dip = fingers[..., 0, :], fingers[..., 1, :], fingers[..., 2, :]
    metacarpal = mcp - wrist
    proximal = pip - mcp
    middle = dip - pip
    return _unsigned_angle(metacarpal, proximal) + _unsigned_angle(proximal, middle)


def stack_markers(markers: Mapping[str, FloatArray], marker_set: MarkerSet) -> FloatArray:
    """The markers of ``marker_set`` as one ``(n, 16, 3)`` array (validated).

    Raises:
        ParameterError: a marker is missing (``markers.<NAME>``) or not ``(n, 3)``.
    """
    names = marker_set.names
    missing = [m for m in names if m not in markers]
    if missing:
        also = f" (also missing: {', '.join(missing[1:])})" if len(missing) > 1 else ""
        raise ParameterError(f"markers.{missing[0]}", f"missing{also}")
    first = np.asarray(markers[names[0]])
    if first.ndim != 2 or first.shape[1] != 3:
        raise ParameterError(f"markers.{names[0]}", f"must be (n, 3), got {first.shape}")
    out = np.empty((first.shape[0], MARKERS_PER_HAND, 3))
    for k, name in enumerate(names):
        arr = np.asarray(markers[name], dtype=np.float64)
        if arr.shape != first.shape:
            raise ParameterError(
                f"markers.{name}", f"must be {first.shape} like {names[0]}, got {arr.shape}"
            )
        if np.any(np.isinf(arr)):
            raise ParameterError(f"markers.{name}", "must be finite or NaN (occluded), not inf")
        out[:, k, :] = arr
    return out


def bending_angles(markers: Mapping[str, FloatArray], marker_set: MarkerSet) -> FloatArray:
    """Each finger's bending angle, rad, ``(n, 5)`` in ``FINGERS`` order.

    With the wrist marker W and a finger's markers M (MCP), P (PIP), D (DIP):

        bending = ∠(W→M, M→P) + ∠(M→P, P→D)

    the flexion measurable at the MCP joint plus that at the PIP joint, each
    the unsigned angle between consecutive segments (0 when they are in line).
    A straight finger in line with the wrist reads 0; flexion is positive. The
    DIP joint's own flexion is not measurable (no fingertip marker in the
    paper's set). Unsigned angles are the same for a mirrored marker set, so a
    left hand in a lab frame needs no special handling; they cannot tell
    hyperextension from flexion (``docs/mirror.md``).

    Args:
        markers: marker name → ``(n, 3)`` positions; NaN rows are occluded.
        marker_set: which names are the wrist and each finger's joints.

    Returns:
        ``(n, 5)``, NaN where a needed marker is NaN.
    """
    return bending_angles_from_points(stack_markers(markers, marker_set))


def reflect_markers(
    markers: Mapping[str, FloatArray], normal: tuple[float, float, float] = (1.0, 0.0, 0.0)
) -> dict[str, FloatArray]:
    """The mirror image of a marker set through the plane through the origin with ``normal``.

    A left hand is the mirror image of a right hand: this is how a test, or a
    lab, turns one into the other. :func:`bending_angles` gives the same angles
    for both.
    """
    n = np.asarray(normal, dtype=np.float64)
    norm = float(np.linalg.norm(n))
    if not math.isfinite(norm) or norm == 0.0:
        raise ParameterError("normal", "must be a finite non-zero vector")
    n = n / norm
    householder = np.eye(3) - 2.0 * np.outer(n, n)
    return {k: np.asarray(v, dtype=np.float64) @ householder.T for k, v in markers.items()}


def contralateral(angles_rad: FloatArray, healthy_side: Side) -> FloatArray:
    """The affected hand's finger angles from the healthy hand's: finger by finger.

    Mirror mode pairs fingers anatomically (the healthy left thumb drives the
    affected right thumb, and so on), and every ``(5,)`` array in pamdash is in
    anatomical order (``FINGERS``), whichever hand it belongs to. So nothing is
    reordered: this returns a copy, and exists so that the pairing is stated
    and the side checked where a mapping is set up. Bending angles are
    flexion magnitudes, the same for either hand.

    Raises:
        ParameterError: ``healthy_side`` is not "left" or "right", or the
            angles are not ``(..., 5)``.
    """
    if healthy_side not in ("left", "right"):
        raise ParameterError("healthy_side", f"must be 'left' or 'right', got {healthy_side!r}")
    a = np.array(angles_rad, dtype=np.float64)
    if a.ndim == 0 or a.shape[-1] != N_FINGERS:
        raise ParameterError("angles_rad", f"must be (..., {N_FINGERS}), got {a.shape}")
    return a


# -- gaps ---------------------------------------------------------------------------


class Gap(NamedTuple):
    """A run of missing frames, ``start_frame`` to ``end_frame`` inclusive (0-based)."""

    start_frame: int
    end_frame: int

    @property
    def frames(self) -> int:
        return self.end_frame - self.start_frame + 1

    def duration_s(self, rate_hz: float) -> float:
        """Missing frames × frame period: 20 frames at 200 Hz are 0.1 s."""
        return self.frames / rate_hz


def _runs(mask: npt.ArrayLike) -> list[Gap]:
    """Runs of True in a 1-D boolean array."""
    missing = np.asarray(mask, dtype=bool)
    if not missing.any():
        return []
    edges = np.diff(np.concatenate(([False], missing, [False])).astype(np.int8))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return [Gap(int(s), int(e)) for s, e in zip(starts, ends, strict=True)]


def fill_gaps(
    x: FloatArray,
    rate_hz: float,
    max_gap_s: float = 0.1,
    method: Literal["cubic", "linear"] = "cubic",
) -> tuple[FloatArray, list[Gap]]:
    """Interpolate short gaps; leave long ones, and those at either end, as NaN.

    A frame is missing if any of its values is NaN. A gap between two seen
    frames is filled if it lasts at most ``max_gap_s`` (missing frames × frame
    period); the fill is a cubic spline through all seen frames (``"cubic"``,
    linear with fewer than four) or linear between the gap's neighbours
    (``"linear"``). Nothing is extrapolated: a gap touching the first or last
    frame stays NaN whatever its length.

    Args:
        x: ``(n,)`` or ``(n, k)``, NaN where missing.
        rate_hz: frame rate, Hz.
        max_gap_s: longest gap filled, s.
        method: ``"cubic"`` or ``"linear"``.

    Returns:
        ``(filled, unfilled)``: a filled copy, and the gaps left NaN.
    """
    require_finite_in_range("rate_hz", rate_hz, 0.0, 1e6, low_inclusive=False)
    require_finite_in_range("max_gap_s", max_gap_s, 0.0, 1e6)
    if method not in ("cubic", "linear"):
        raise ParameterError("method", f"must be 'cubic' or 'linear', got {method!r}")
    arr = np.array(x, dtype=np.float64)
    if arr.ndim not in (1, 2):
        raise ParameterError("x", f"must be (n,) or (n, k), got {arr.shape}")
    cols = arr.reshape(arr.shape[0], -1)
    missing = np.isnan(cols).any(axis=1)
    cols[missing] = np.nan  # a partly seen frame is missing as a whole
    gaps = _runs(missing)
    if not gaps:
        return arr, []
    n = cols.shape[0]
    # 1e-9: 20 frames at 200 Hz are 0.1 s, whatever the rounding of 20 / 200.
    max_frames = math.floor(max_gap_s * rate_hz + 1e-9)
    fill = [g for g in gaps if g.start_frame > 0 and g.end_frame < n - 1 and g.frames <= max_frames]
    unfilled = [g for g in gaps if g not in fill]
    if fill:
        seen = np.flatnonzero(~missing)
        idx = np.concatenate([np.arange(g.start_frame, g.end_frame + 1) for g in fill])
        if method == "cubic" and seen.size >= 4:
            spline = CubicSpline(seen, cols[seen], axis=0)
            cols[idx] = spline(idx)
        else:
            for j in range(cols.shape[1]):
                cols[idx, j] = np.interp(idx, seen, cols[seen, j])
    return cols.reshape(arr.shape), unfilled


@dataclass(frozen=True)
class GapReport:
    """What :func:`fill_marker_gaps` did, per marker.

    Attributes:
        rate_hz: frame rate of the take, Hz.
        max_gap_s: the longest gap that was filled, s.
        filled: marker → gaps interpolated.
        unfilled: marker → gaps left NaN (too long, or at an end of the take).
        n_frames: frames in the take.
    """

    rate_hz: float
    max_gap_s: float
    filled: dict[str, list[Gap]]
    unfilled: dict[str, list[Gap]]
    n_frames: int
    marker_set: MarkerSet

    def problems(self) -> list[str]:
        """One sentence per gap left NaN, naming finger(s), marker, frames and times.

        e.g. ``"index: INDEX_PIP occluded at frames 120-180 (0.600-0.900 s, 0.305 s),
        left as gap"``; frames are 0-based indices into the take.
        """
        out: list[str] = []
        for marker in self.marker_set.names:
            for g in self.unfilled.get(marker, []):
                users = self.marker_set.fingers_using(marker)
                who = "all fingers" if len(users) == N_FINGERS else ", ".join(users)
                t0, t1 = g.start_frame / self.rate_hz, g.end_frame / self.rate_hz
                if g.frames == self.n_frames:
                    what = f"never seen (all {g.frames} frames)"
                else:
                    span = f"{t0:.3f}-{t1:.3f} s, {g.duration_s(self.rate_hz):.3f} s"
                    what = f"occluded at frames {g.start_frame}-{g.end_frame} ({span})"
                    edge = g.start_frame == 0 or g.end_frame == self.n_frames - 1
                    what += ", at the edge of the take" if edge else ""
                out.append(f"{who}: {marker} {what}, left as gap")
        return out

    def filled_notes(self) -> list[str]:
        """One sentence per gap interpolated, naming the marker, frames and times, e.g.
        ``"INDEX_PIP (index PIP): gap at frames 100-110 (0.500-0.550 s, 0.055 s) filled"``."""
        out: list[str] = []
        for marker in self.marker_set.names:
            for g in self.filled.get(marker, []):
                t0, t1 = g.start_frame / self.rate_hz, g.end_frame / self.rate_hz
                out.append(
                    f"{marker} ({self.marker_set.role(marker)}): gap at frames "
                    f"{g.start_frame}-{g.end_frame} ({t0:.3f}-{t1:.3f} s, "
                    f"{g.duration_s(self.rate_hz):.3f} s) filled"
                )
        return out

    def summary(self) -> str:
        """One line on what was filled, e.g. ``"filled 3 gaps ≤ 0.1 s in 2 markers"``."""
        n = sum(len(v) for v in self.filled.values())
        markers = sum(1 for v in self.filled.values() if v)
        return f"filled {n} gaps of at most {self.max_gap_s:g} s in {markers} markers"


def fill_marker_gaps(
    markers: Mapping[str, FloatArray],
    marker_set: MarkerSet,
    rate_hz: float,
    max_gap_s: float = 0.1,
    method: Literal["cubic", "linear"] = "cubic",
) -> tuple[dict[str, FloatArray], GapReport]:
    """:func:`fill_gaps` on every marker of ``marker_set``, with a report of what is bad."""
    stacked = stack_markers(markers, marker_set)
    filled_markers: dict[str, FloatArray] = {}
    filled: dict[str, list[Gap]] = {}
    unfilled: dict[str, list[Gap]] = {}
    for k, name in enumerate(marker_set.names):
        before = _runs(np.isnan(stacked[:, k, :]).any(axis=1))
        out, left = fill_gaps(stacked[:, k, :], rate_hz, max_gap_s, method)
        filled_markers[name] = out
        filled[name] = [g for g in before if g not in left]
        unfilled[name] = left
    report = GapReport(rate_hz, max_gap_s, filled, unfilled, stacked.shape[0], marker_set)
    return filled_markers, report


# -- smoothing ------------------------------------------------------------------------


def _alpha(cutoff_hz: FloatArray | float, dt: float) -> FloatArray:
    """Smoothing factor of a first-order low-pass filter: 1 / (1 + τ/dt), τ = 1/(2π fc)."""
    tau = 1.0 / (2.0 * math.pi * np.asarray(cutoff_hz, dtype=np.float64))
    return np.asarray(1.0 / (1.0 + tau / dt), dtype=np.float64)


def _check_step(x: FloatArray, dt: float, n: int) -> tuple[FloatArray, float]:
    arr = np.asarray(x, dtype=np.float64)
    if arr.shape != (n,):
        raise ParameterError("x", f"must be ({n},), got {arr.shape}")
    d = float(dt)
    if not math.isfinite(d) or d < 0.0:
        raise ParameterError("dt", f"must be a finite time step >= 0 s, got {d!r}")
    return arr, d


class LowPassFilter:
    """First-order low-pass filter, per channel, at ``cutoff_hz``.

    ``y ← y + α (x − y)`` with α = dt / (τ + dt), τ = 1 / (2π fc): the
    exponential smoother of Casiez et al. (2012). On a ramp its output lags by
    exactly τ = :attr:`delay_s` once settled (for any constant dt), which is
    also the analogue filter's group delay at low frequency.

    The first sample passes through unchanged. A NaN input makes that channel's
    output NaN and restarts it: the first sample after a dropout passes
    through, rather than being blended with a stale value. ``dt == 0`` (a
    repeated timestamp) returns the previous output.
    """

    def __init__(self, cutoff_hz: float, n: int = N_FINGERS) -> None:
        self.cutoff_hz = require_finite_in_range(
            "cutoff_hz", cutoff_hz, 0.0, 1e6, low_inclusive=False
        )
        self.n = n
        self._y = np.full(n, np.nan)

    @property
    def delay_s(self) -> float:
        """Lag of the output behind a ramp (group delay at low frequency): 1 / (2π fc), s."""
        return 1.0 / (2.0 * math.pi * self.cutoff_hz)

    def reset(self) -> None:
        self._y[:] = np.nan

    def step(self, x: FloatArray, dt: float) -> FloatArray:
        """Filter one sample ``(n,)`` taken ``dt`` s after the previous one."""
        arr, d = _check_step(x, dt, self.n)
        if d == 0.0:
            return self._y.copy()
        a = _alpha(self.cutoff_hz, d)
        fresh = np.isnan(self._y)
        self._y = np.where(fresh, arr, self._y + a * (arr - self._y))
        return self._y.copy()


class OneEuroFilter:
    """The 1€ filter (Casiez, Roussel and Vogel, CHI 2012), per channel.

    A first-order low-pass filter whose cutoff rises with speed:
    ``fc = min_cutoff_hz + beta · |ẋ|``, where ẋ is the derivative low-passed at
    ``d_cutoff_hz``. Still, it smooths at ``min_cutoff_hz`` and lags by
    :attr:`delay_s` = 1 / (2π min_cutoff); moving at speed v (rad/s) it lags by
    :meth:`delay_at_speed_s` = 1 / (2π (min_cutoff + beta v)), less.

    Departure from the 2019 reference code: the derivative is the difference of
    successive *raw* samples; the reference differences the raw sample against
    the previous *filtered* value, which on a ramp overstates the speed by the
    factor 1 + lag/dt. With the raw difference the lag has the closed form above.

    NaN inputs and ``dt == 0`` behave as in :class:`LowPassFilter`.
    """

    def __init__(
        self,
        min_cutoff_hz: float = 1.0,
        beta: float = 0.0,
        d_cutoff_hz: float = 1.0,
        n: int = N_FINGERS,
    ) -> None:
        self.min_cutoff_hz = require_finite_in_range(
            "min_cutoff_hz", min_cutoff_hz, 0.0, 1e6, low_inclusive=False
        )
        self.beta = require_finite_in_range("beta", beta, 0.0, 1e6)
        self.d_cutoff_hz = require_finite_in_range(
            "d_cutoff_hz", d_cutoff_hz, 0.0, 1e6, low_inclusive=False
        )
        self.n = n
        self._x_raw = np.full(n, np.nan)
        self._y = np.full(n, np.nan)
        self._dx = np.zeros(n)

    @property
    def delay_s(self) -> float:
        """Lag at rest or on a slow ramp (the largest lag): 1 / (2π min_cutoff_hz), s."""
        return 1.0 / (2.0 * math.pi * self.min_cutoff_hz)

    def delay_at_speed_s(self, speed: float) -> float:
        """Settled lag behind a ramp of ``speed`` (rad/s): 1 / (2π (min_cutoff + beta·|speed|))."""
        return 1.0 / (2.0 * math.pi * (self.min_cutoff_hz + self.beta * abs(speed)))

    def reset(self) -> None:
        self._x_raw[:] = np.nan
        self._y[:] = np.nan
        self._dx[:] = 0.0

    def step(self, x: FloatArray, dt: float) -> FloatArray:
        """Filter one sample ``(n,)`` taken ``dt`` s after the previous one."""
        arr, d = _check_step(x, dt, self.n)
        if d == 0.0:
            return self._y.copy()
        fresh = np.isnan(self._y) | np.isnan(arr)
        with np.errstate(invalid="ignore"):
            raw_rate = (arr - self._x_raw) / d
        self._dx = np.where(
            fresh, 0.0, self._dx + _alpha(self.d_cutoff_hz, d) * (raw_rate - self._dx)
        )
        cutoff = self.min_cutoff_hz + self.beta * np.abs(self._dx)
        a = _alpha(cutoff, d)
        self._y = np.where(fresh, arr, self._y + a * (arr - self._y))
        self._x_raw = arr.copy()
        return self._y.copy()


# -- the mapping ------------------------------------------------------------------------


def _five(name: str, value: Any, *, positive: bool = False) -> FloatArray:
    arr = np.array(value, dtype=np.float64)
    if arr.shape != (N_FINGERS,) or not np.all(np.isfinite(arr)):
        raise ParameterError(name, f"must be {N_FINGERS} finite angles, rad, got {value!r}")
    if positive and np.any(arr <= 0.0):
        raise ParameterError(name, f"must be > 0 rad for every finger, got {arr.tolist()}")
    if np.any(arr < 0.0):
        raise ParameterError(name, f"must be >= 0 rad (a magnitude), got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class MirrorMapping:
    """Healthy-hand bending angles → affected-hand desired angles, finger by finger.

    All ranges are magnitudes, rad, ``(5,)`` in ``FINGERS`` order, as Table 2 and
    :class:`~hardware.calibration.RangeOfMotion`: flexion is positive, extension
    negative. Per finger, the healthy hand's flexion side ``[0, healthy_flexion]``
    (measured from ``healthy_neutral_rad``) is scaled linearly onto
    ``[0, affected_flexion]``, and its extension side ``[-healthy_extension, 0]``
    onto ``[-affected_extension, 0]``; the result is clipped to the affected
    range, so it never leaves it, whatever the input (NaN stays NaN: the caller
    decides what a dropout does).

    Attributes:
        healthy_flexion_rad: the healthy finger's flexion beyond neutral, > 0.
        healthy_extension_rad: its extension beyond neutral, >= 0 (0: the
            extension side maps to 0).
        affected_flexion_rad, affected_extension_rad: the affected finger's
            measured range, >= 0.
        healthy_neutral_rad: the healthy hand's bending angle that maps to 0
            (the hand relaxed flat): marker-based angles are unsigned and read a
            few degrees on a flat hand. Default 0.
    """

    healthy_flexion_rad: FloatArray
    healthy_extension_rad: FloatArray
    affected_flexion_rad: FloatArray
    affected_extension_rad: FloatArray
    healthy_neutral_rad: FloatArray = field(default_factory=lambda: np.zeros(N_FINGERS))

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(
            self,
            "healthy_flexion_rad",
            _five("healthy_flexion_rad", self.healthy_flexion_rad, positive=True),
        )
        for name in ("healthy_extension_rad", "affected_flexion_rad", "affected_extension_rad"):
            set_(self, name, _five(name, getattr(self, name)))
        neutral = np.array(self.healthy_neutral_rad, dtype=np.float64)
        if neutral.shape != (N_FINGERS,) or not np.all(np.isfinite(neutral)):
            raise ParameterError("healthy_neutral_rad", f"must be {N_FINGERS} finite angles, rad")
        neutral.setflags(write=False)
        set_(self, "healthy_neutral_rad", neutral)

    def map(self, angles_rad: FloatArray) -> FloatArray:
        """Desired angles ``(..., 5)`` for the affected hand, within its range."""
        a = np.asarray(angles_rad, dtype=np.float64)
        if a.ndim == 0 or a.shape[-1] != N_FINGERS:
            raise ParameterError("angles_rad", f"must be (..., {N_FINGERS}), got {a.shape}")
        d = a - self.healthy_neutral_rad
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # inf clips
            flex = d / self.healthy_flexion_rad * self.affected_flexion_rad
            ext_scale = np.where(
                self.healthy_extension_rad > 0.0,
                self.affected_extension_rad / self.healthy_extension_rad,
                0.0,
            )
            ext = d * ext_scale
        # inf · 0 is NaN: an infinite input on a finger with no range there maps to 0.
        flex = np.where(np.isnan(flex), 0.0, flex)
        ext = np.where(np.isnan(ext), 0.0, ext)
        out = np.where(d >= 0.0, flex, ext)
        out = np.clip(out, -self.affected_extension_rad, self.affected_flexion_rad)
        out[np.isnan(a)] = np.nan
        return np.asarray(out, dtype=np.float64)


def healthy_range(
    angles_rad: FloatArray, neutral_rad: FloatArray | None = None, percentile: float = 99.0
) -> tuple[FloatArray, FloatArray]:
    """The healthy hand's flexion and extension beyond neutral, from a calibration take.

    Args:
        angles_rad: ``(n, 5)`` bending angles of a take in which the person
            opened and closed the hand fully; NaN frames are ignored.
        neutral_rad: ``(5,)``, the angle that maps to 0; default zeros.
        percentile: the flexed end is this percentile of each finger's angles,
            the extended end the complementary one (robust to a stray frame).

    Returns:
        ``(flexion_rad, extension_rad)``, each ``(5,)`` and >= 0, as
        :class:`MirrorMapping` takes them.
    """
    require_finite_in_range("percentile", percentile, 50.0, 100.0)
    a = np.asarray(angles_rad, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != N_FINGERS:
        raise ParameterError("angles_rad", f"must be (n, {N_FINGERS}), got {a.shape}")
    seen = ~np.isnan(a)
    if not np.all(seen.any(axis=0)):
        blind = [FINGERS[i] for i in np.flatnonzero(~seen.any(axis=0))]
        raise ParameterError("angles_rad", f"no angle at all for {', '.join(blind)}")
    neutral = np.zeros(N_FINGERS) if neutral_rad is None else np.asarray(neutral_rad, float)
    high = np.nanpercentile(a, percentile, axis=0)
    low = np.nanpercentile(a, 100.0 - percentile, axis=0)
    return np.maximum(high - neutral, 0.0), np.maximum(neutral - low, 0.0)
