"""Where the healthy hand's finger angles come from, for mirror mode (``docs/mirror.md``).

Recorded takes (:class:`Take`, in :mod:`~hardware.takes.take`):

* :func:`read_c3d` (:mod:`~hardware.takes.c3d`): a motion-capture take (C3D, read with
  ezc3d), markers as in :data:`~pamcore.mirror.PAPER_MARKERS` or a lab's own
  :class:`~pamcore.mirror.MarkerSet`;
* :func:`read_marker_csv` (:mod:`~hardware.takes.csv`): the same markers as a CSV table;
* :func:`read_angle_csv` (:mod:`~hardware.takes.csv`): five bending angles as a CSV table
  (a recorded take).

Markers become angles in :mod:`~hardware.takes.markers` (gaps filled, noise estimated, a
noisy take smoothed).

Live sources (:class:`AngleSource`: ``pull()`` and ``close()``, in
:mod:`~hardware.takes.live`):

* :class:`LslAngleSource`: a Lab Streaming Layer stream of five angles or of
  the 16 markers, timestamps on ``time.perf_counter()``'s clock;
* :class:`GloveAngleSource`: a second glove worn on the healthy hand, read
  only (it never commands a valve);
* :class:`TakeRecorder` (:mod:`~hardware.takes.recording`) turns what a live source gave
  into a :class:`Take`.

Every file error is a :class:`TakeError` whose message is one sentence naming
what is wrong and where (marker, line, frame). ezc3d reads a C3D file only
after :func:`check_c3d` has validated its header and parameter section in
Python, because ezc3d crashes the process (segmentation fault, abort) or hangs
on some corrupt files.
"""

from hardware.takes.c3d import MM_PER_UNIT, C3dLayout, check_c3d, read_c3d
from hardware.takes.csv import ANGLE_COLUMNS, read_angle_csv, read_marker_csv, write_angle_csv
from hardware.takes.live import (
    LSL_ANGLE_CHANNELS,
    LSL_MARKER_CHANNELS,
    AngleSource,
    GloveAngleSource,
    LslAngleSource,
    Sample,
    SourceError,
    lsl_to_perf_counter_s,
    open_lsl_inlet,
    resolve_lsl_stream,
)
from hardware.takes.markers import MARKER_NOISE_WARN_MM, SMOOTH_CUTOFF_HZ, noise_rms
from hardware.takes.recording import TakeRecorder
from hardware.takes.take import DEFAULT_MAX_GAP_S, MAX_TAKE_BYTES, Take, TakeError

__all__ = [
    "ANGLE_COLUMNS",
    "DEFAULT_MAX_GAP_S",
    "LSL_ANGLE_CHANNELS",
    "LSL_MARKER_CHANNELS",
    "MARKER_NOISE_WARN_MM",
    "MAX_TAKE_BYTES",
    "MM_PER_UNIT",
    "SMOOTH_CUTOFF_HZ",
    "AngleSource",
    "C3dLayout",
    "GloveAngleSource",
    "LslAngleSource",
    "Sample",
    "SourceError",
    "Take",
    "TakeError",
    "TakeRecorder",
    "check_c3d",
    "lsl_to_perf_counter_s",
    "noise_rms",
    "open_lsl_inlet",
    "read_angle_csv",
    "read_c3d",
    "read_marker_csv",
    "resolve_lsl_stream",
    "write_angle_csv",
]
