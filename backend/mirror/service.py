"""Takes without HTTP: import (C3D, marker CSV, angle CSV), storage, playback.

A take's angles are stored as a compressed ``.npz`` (``t_s``, ``angles_rad``); a
file that does not import is refused with the importer's sentence
(:class:`~hardware.takes.TakeError`) and nothing is stored.
"""

from __future__ import annotations

import io
import tomllib
from typing import TYPE_CHECKING

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.mirror.schemas import MarkerSetOut, TakeOut, TakePreview
from backend.storage.models import MarkerSetRecord, TakeRecord, User
from hardware.takes import Take, TakeError, read_angle_csv, read_c3d, read_marker_csv
from pamcore.exceptions import ParameterError
from pamcore.mirror import PAPER_MARKERS, MarkerSet, MirrorMapping, contralateral, healthy_range
from pamcore.model import FloatArray
from pamcore.parameters import N_FINGERS
from pamcore.trajectories import RecordedTrajectory

if TYPE_CHECKING:  # sessions build mirror sessions from this module
    from backend.sessions.service import SessionRegistry

FORMATS = ("c3d", "marker-csv", "angle-csv")
PREVIEW_POINTS = 500
SHIPPED_MARKER_SETS: dict[str, MarkerSet] = {"paper": PAPER_MARKERS}
"""Marker sets every installation has; a lab adds its own (``POST /marker-sets``)."""


class MarkerSetError(ValueError):
    """A marker set cannot be used: unknown name, a name taken, or a bad TOML file."""


def marker_set_named(db: Session, name: str) -> MarkerSet:
    """A shipped or uploaded marker set by its name.

    Raises:
        MarkerSetError: no set has that name (the message lists those that exist).
    """
    if name in SHIPPED_MARKER_SETS:
        return SHIPPED_MARKER_SETS[name]
    rec = db.scalars(select(MarkerSetRecord).where(MarkerSetRecord.name == name)).first()
    if rec is None:
        known = [*SHIPPED_MARKER_SETS, *db.scalars(select(MarkerSetRecord.name))]
        raise MarkerSetError(f"no marker set is named {name!r}; there are: {', '.join(known)}")
    return MarkerSet.from_mapping(rec.definition, f"marker set {name!r}")


def parse_marker_set(data: bytes, filename: str) -> MarkerSet:
    """A marker set from an uploaded TOML file (layout in ``docs/mirror.md``).

    Raises:
        MarkerSetError: one sentence naming the file and the line or field.
    """
    try:
        table = tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise MarkerSetError(f"{filename!r} is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise MarkerSetError(f"{filename!r} is not valid TOML: {exc}") from None
    try:
        return MarkerSet.from_mapping(table, filename)
    except ParameterError as exc:
        raise MarkerSetError(f"{filename!r}: {exc}") from None


def store_marker_set(db: Session, user: User, name: str, marker_set: MarkerSet) -> MarkerSetRecord:
    """Keep an uploaded marker set under ``name``.

    Raises:
        MarkerSetError: the name is taken (by a shipped or an uploaded set).
    """
    taken = (
        name in SHIPPED_MARKER_SETS
        or db.scalars(select(MarkerSetRecord.id).where(MarkerSetRecord.name == name)).first()
    )
    if taken:
        raise MarkerSetError(f"a marker set is already named {name!r}")
    rec = MarkerSetRecord(
        name=name, definition=marker_set.model_dump(mode="json"), created_by_id=user.id
    )
    db.add(rec)
    db.flush()
    return rec


def marker_sets(db: Session) -> list[MarkerSetOut]:
    """Every marker set a take may be uploaded with: the shipped ones, then the lab's."""
    shipped = [
        MarkerSetOut(name=n, shipped=True, markers=list(m.names))
        for n, m in SHIPPED_MARKER_SETS.items()
    ]
    stored = db.scalars(select(MarkerSetRecord).order_by(MarkerSetRecord.name))
    return shipped + [
        MarkerSetOut(
            name=r.name, shipped=False, markers=list(MarkerSet.from_mapping(r.definition).names)
        )
        for r in stored
    ]


def import_take(
    data: bytes, filename: str, fmt: str | None, marker_set: MarkerSet = PAPER_MARKERS
) -> Take:
    """Read an uploaded file; the format from ``fmt`` or the file's extension; marker
    files with ``marker_set``'s names.

    Raises:
        TakeError: naming what is wrong (and which marker or frame).
    """
    if fmt is None:
        if filename.lower().endswith(".c3d"):
            fmt = "c3d"
        elif filename.lower().endswith(".csv"):
            fmt = "angle-csv" if b"_rad" in data[:4096].split(b"\n", 1)[0] else "marker-csv"
        else:
            raise TakeError(
                f"{filename!r}: say the format ({', '.join(FORMATS)}); "
                "the file name does not end in .c3d or .csv"
            )
    if fmt == "c3d":
        return read_c3d(data, marker_set, name=filename)
    if fmt == "marker-csv":
        return read_marker_csv(data, marker_set, name=filename)
    if fmt == "angle-csv":
        return read_angle_csv(data, name=filename)
    raise TakeError(f"unknown format {fmt!r}; allowed: {', '.join(FORMATS)}")


def store(db: Session, user: User, patient_id: int, name: str, take: Take) -> TakeRecord:
    buf = io.BytesIO()
    np.savez_compressed(buf, t_s=take.t_s, angles_rad=take.angles_rad)
    rec = TakeRecord(
        patient_id=patient_id,
        name=name,
        source=take.source[:256],
        rate_hz=take.rate_hz,
        frames=take.n_frames,
        duration_s=take.duration_s,
        bad=list(take.bad),
        notes=list(take.notes),
        payload=buf.getvalue(),
        noise={"marker_mm": take.marker_noise_mm, "angle_rad": take.angle_noise_rad}
        if take.marker_noise_mm
        else None,
        created_by_id=user.id,
    )
    db.add(rec)
    db.flush()
    return rec


def takes(db: Session, patient_id: int) -> list[TakeRecord]:
    """The patient's takes, newest first."""
    stmt = select(TakeRecord).where(TakeRecord.patient_id == patient_id)
    return list(db.scalars(stmt.order_by(TakeRecord.id.desc())))


def delete_take(db: Session, live: SessionRegistry, rec: TakeRecord) -> None:
    """Delete the take.

    Raises:
        ConflictError: a live session plays it.
    """
    live.refuse_while_live(db, "take_id", rec.id, f"take {rec.id}")
    db.delete(rec)


def angles(rec: TakeRecord) -> tuple[FloatArray, FloatArray]:
    with np.load(io.BytesIO(rec.payload)) as z:
        return np.asarray(z["t_s"]), np.asarray(z["angles_rad"])


def preview(rec: TakeRecord) -> TakePreview:
    t, a = angles(rec)
    step = max(1, -(-len(t) // PREVIEW_POINTS))  # ceiling: at most PREVIEW_POINTS
    rows = [[None if np.isnan(v) else float(v) for v in row] for row in a[::step]]
    return TakePreview(
        **TakeOut.model_validate(rec).model_dump(), t_s=t[::step].tolist(), angles_rad=rows
    )


def _hold_gaps(a: FloatArray) -> FloatArray:
    """Long gaps (left NaN by the import) bridged linearly, so playback stays defined."""
    out = a.copy()
    idx = np.arange(len(a))
    for i in range(N_FINGERS):
        ok = np.isfinite(a[:, i])
        out[:, i] = np.interp(idx, idx[ok], a[ok, i]) if ok.any() else 0.0
    return out


def playback(
    rec: TakeRecord,
    healthy_side: str,
    affected_flexion_rad: FloatArray,
    affected_extension_rad: FloatArray,
    cutoff_hz: float,
) -> RecordedTrajectory:
    """The affected hand's trajectory from a take: the take's own range mapped onto the
    affected hand's (never beyond it), played back zero-phase filtered."""
    t, a = angles(rec)
    healthy = contralateral(_hold_gaps(a), healthy_side)  # type: ignore[arg-type]
    # Marker angles are unsigned: the open hand reads a few degrees, not 0. Its 1st
    # percentile is the neutral, so the open hand maps to rest.
    neutral = np.nanpercentile(healthy, 1.0, axis=0)
    flex, ext = healthy_range(healthy, neutral)
    mapping = MirrorMapping(
        np.maximum(flex, 0.05),
        ext,
        affected_flexion_rad,
        affected_extension_rad,
        healthy_neutral_rad=neutral,
    )
    rate = min(rec.rate_hz, 200.0)
    return RecordedTrajectory(
        t, mapping.map(healthy), rate_hz=rate, cutoff_hz=min(cutoff_hz, 0.45 * rate)
    )
