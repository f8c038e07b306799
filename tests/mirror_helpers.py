"""A synthetic healthy hand for the mirror-mode tests: forward kinematics, C3D takes, and
a live LSL outlet of finger angles.

The hand: the wrist marker at the origin of the hand frame, each finger's
metacarpal along a direction in the hand's plane, and the MCP and PIP joints
flexing by known angles. Each joint rotates its distal segment by its angle
about an axis perpendicular to the proximal segment, so the unsigned angle
between consecutive segments is that joint angle exactly; the truth for
:func:`pamcore.mirror.bending_angles` is MCP + PIP. The whole hand is then
rotated, translated and scaled (metres or millimetres) into the lab's frame.
"""

from __future__ import annotations

import threading
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pylsl  # type: ignore[import-untyped]

from pamcore.mirror import MARKERS_PER_HAND, PAPER_MARKERS, MarkerSet
from pamcore.model import FloatArray
from pamcore.parameters import N_FINGERS

SEGMENTS_M = np.array(
    [  # wrist→MCP, MCP→PIP, PIP→DIP per finger, m (adult hand, roughly)
        [0.045, 0.035, 0.030],
        [0.085, 0.042, 0.025],
        [0.085, 0.046, 0.028],
        [0.080, 0.042, 0.026],
        [0.075, 0.033, 0.020],
    ]
)
SPREAD_RAD = np.array([0.75, 0.22, 0.0, -0.18, -0.35])
"""Direction of each metacarpal in the hand's plane (the thumb's well off the others)."""


def rotation(axis: FloatArray, angle: float) -> FloatArray:
    """Rotation matrix about ``axis`` (any length) by ``angle`` (Rodrigues)."""
    k = np.asarray(axis, dtype=np.float64)
    k = k / np.linalg.norm(k)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    out = np.eye(3) + np.sin(angle) * kx + (1.0 - np.cos(angle)) * (kx @ kx)
    return np.asarray(out, dtype=np.float64)


def finger_points(
    mcp_rad: FloatArray,
    pip_rad: FloatArray,
    segments_m: FloatArray = SEGMENTS_M,
    bend_axes: FloatArray | None = None,
) -> FloatArray:
    """Markers in the hand frame, ``(n, 16, 3)``, for joint angles ``(n, 5)`` each.

    ``bend_axes`` ``(5, 2, 3)``: a direction per joint from which the rotation
    axis is taken (its part perpendicular to the proximal segment); default:
    flexion towards -z (the palm), about the hand-plane axis across the finger.

    Raises:
        ValueError: a hint lies (nearly) along its segment, so it names no axis.
    """
    mcp = np.atleast_2d(np.asarray(mcp_rad, dtype=np.float64))
    pip = np.atleast_2d(np.asarray(pip_rad, dtype=np.float64))
    n = mcp.shape[0]
    out = np.zeros((n, MARKERS_PER_HAND, 3))
    for f in range(N_FINGERS):
        d0 = np.array([np.cos(SPREAD_RAD[f]), np.sin(SPREAD_RAD[f]), 0.0])
        across = np.array([-np.sin(SPREAD_RAD[f]), np.cos(SPREAD_RAD[f]), 0.0])
        hint1 = across if bend_axes is None else bend_axes[f, 0]
        hint2 = across if bend_axes is None else bend_axes[f, 1]
        a1 = _across(hint1, d0)
        m = segments_m[f, 0] * d0
        for k in range(n):
            d1 = rotation(a1, mcp[k, f]) @ d0
            a2 = _across(hint2, d1)
            d2 = rotation(a2, pip[k, f]) @ d1
            p = m + segments_m[f, 1] * d1
            out[k, 1 + 3 * f] = m
            out[k, 2 + 3 * f] = p
            out[k, 3 + 3 * f] = p + segments_m[f, 2] * d2
    return out


def _across(hint: FloatArray, segment: FloatArray) -> FloatArray:
    """The part of ``hint`` perpendicular to ``segment``: the joint's rotation axis."""
    h = hint / np.linalg.norm(hint)
    axis = h - (h @ segment) * segment
    if np.linalg.norm(axis) < 0.1:
        raise ValueError("a joint axis hint lies (nearly) along its segment")
    return axis


def to_lab(points: FloatArray, rot: FloatArray, shift: FloatArray, scale: float) -> FloatArray:
    """Hand frame → lab frame: ``scale · (R p) + shift`` for every marker."""
    return np.asarray(scale * np.einsum("ij,...j->...i", rot, points) + shift, dtype=np.float64)


def grasp(t_s: FloatArray, period_s: float = 2.0) -> tuple[FloatArray, FloatArray]:
    """MCP and PIP angles ``(n, 5)`` of a repeated grasp (2 s period), rad, as in Figure 19."""
    phase = 0.5 * (1.0 - np.cos(2.0 * np.pi * np.asarray(t_s)[:, None] / period_s))
    mcp = phase * np.array([0.45, 0.9, 0.95, 0.9, 0.85]) + 0.05
    pip = phase * np.array([0.35, 1.1, 1.15, 1.1, 1.0]) + 0.03
    return mcp, pip


def grasp_take_points(
    duration_s: float,
    rate_hz: float,
    noise_mm: float = 0.0,
    seed: int = 0,
    period_s: float = 2.0,
) -> tuple[FloatArray, FloatArray]:
    """A grasp every ``period_s`` in the lab frame in millimetres, the hand drifting as it moves.

    Returns ``(points (n, 16, 3) mm, truth (n, 5) rad)``.
    """
    t = np.arange(round(duration_s * rate_hz)) / rate_hz
    mcp, pip = grasp(t, period_s)
    hand = finger_points(mcp, pip)
    rot = rotation(np.array([0.3, -1.0, 0.4]), 1.1)
    drift = np.column_stack([300 + 40 * np.sin(0.5 * t), 800 + 25 * t, 950 + 10 * np.cos(t)])
    lab = to_lab(hand, rot, np.zeros(3), 1000.0) + drift[:, None, :]
    rng = np.random.default_rng(seed)
    lab = lab + rng.normal(0.0, noise_mm, lab.shape) if noise_mm else lab
    return lab, mcp + pip


def write_c3d(
    path: Path,
    points_mm: FloatArray,
    rate_hz: float,
    labels: list[str] | None = None,
    residuals: FloatArray | None = None,
    units: str | None = "mm",
    marker_set: MarkerSet = PAPER_MARKERS,
) -> Path:
    """Write ``(n, m, 3)`` points as a C3D file with ezc3d; NaN points are occluded."""
    import ezc3d  # type: ignore[import-untyped]  # noqa: PLC0415

    n, m, _ = points_mm.shape
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = np.array([rate_hz])
    c3d["parameters"]["POINT"]["LABELS"]["value"] = list(labels or marker_set.names)
    data = np.ones((4, m, n))
    data[:3] = points_mm.transpose(2, 1, 0)
    c3d["data"]["points"] = data
    if residuals is not None:
        c3d["data"]["meta_points"]["residuals"] = residuals.T[None, :, :].astype(np.float64)
    if units is not None:
        c3d.add_parameter("POINT", "UNITS", [units])
    c3d.write(str(path))
    return path


@contextmanager
def streaming_grasps(
    prefix: str, period_s: float, peak_rad: float, quiet: threading.Event | None = None
) -> Iterator[str]:
    """A real LSL outlet in this process, five finger angles at 100 Hz, every finger
    grasping from 0 to ``peak_rad`` and back every ``period_s``; yields its (unique) name.
    While ``quiet`` is set, it sends nothing (a dropout)."""
    name = f"{prefix}-{uuid.uuid4().hex[:8]}"
    outlet = pylsl.StreamOutlet(
        pylsl.StreamInfo(name, "FingerAngles", N_FINGERS, 100.0, pylsl.cf_float32, name)
    )
    stop = threading.Event()

    def stream() -> None:
        t0 = time.perf_counter()
        while not stop.is_set():
            phase = (time.perf_counter() - t0) / period_s
            if quiet is None or not quiet.is_set():
                outlet.push_sample([float(0.5 * peak_rad * (1 - np.cos(2 * np.pi * phase)))] * 5)
            time.sleep(0.01)

    streamer = threading.Thread(target=stream, name="healthy-hand", daemon=True)
    streamer.start()
    try:
        yield name
    finally:
        stop.set()
        streamer.join()
