"""Surface EMG to movement intention: envelope, rest baseline, onset and offset, switching.

Active training (``docs/active.md``) lets the patient start each movement. With an
EMG electrode pair on the finger flexors (streamed over LSL by ``hardware.emg``),
intention is read from the signal's amplitude, in the steps of the usual
threshold method (Hodges and Bui 1996; Konrad 2005, *The ABC of EMG*):

1. **Band-pass** 20-450 Hz, Butterworth of order 4 per edge, causal
   (:func:`scipy.signal.sosfilt` with carried state). The 20 Hz corner removes movement
   artefact and cable sway (De Luca et al. 2010); 450 Hz keeps the surface EMG's
   power, which lies below about 400-500 Hz (SENIAM, Hermens et al. 2000).
2. **Full-wave rectification**, each rectified sample clipped at
   ``clip_ratio`` × the baseline: an electrode pop or a cable knock, one large spike of
   a few ms, then raises the RMS only by as much as a contraction of that level would,
   and ``min_on_s`` (longer than a clipped spike keeps the RMS up) rejects it.
3. **RMS envelope** over a moving window of ``rms_window_s``; its delay is half the
   window (the window's centre), plus the band-pass's group delay in the pass band
   (:attr:`EmgEnvelope.delay_s`).
4. **Rest baseline**: the median envelope over the first ``baseline_s`` of the
   session, with the patient told to relax (median: a twitch during the rest does not
   raise it).
5. **Onset** when the envelope has stayed at or above ``onset_ratio`` × baseline for
   ``min_on_s``; **offset** when it has stayed below ``offset_ratio`` × baseline for
   ``min_off_s`` (hysteresis, so a contraction near the threshold does not chatter);
   no onset within ``refractory_s`` of an offset.
6. **Switch**: a contraction held for ``switch_hold_s`` since its onset is a *sustained*
   contraction; active mode uses it to switch between assisted grasp and release (the
   paper's future work: EMG-based mode switching).

Several channels: each has its own envelope and baseline; the intention is the largest
of their envelope-to-baseline ratios.

Pure numerics: arrays in, events out; the stream is read in ``hardware``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np
from scipy.signal import butter, group_delay, sosfilt

from pamcore.exceptions import ParameterError, require_finite_in_range
from pamcore.model import FloatArray

MIN_RATE_HZ = 1000.0
"""Slowest EMG sampling accepted: SENIAM recommends at least 1000 Hz for surface EMG, and
the 450 Hz band edge needs more than twice that band's top."""
MAX_RATE_HZ = 10_000.0
MAX_CHANNELS = 16
BUTTER_ORDER = 4
"""Per band edge (24 dB/octave): a stroke patient's limb movement can put artefact of 100
times the rest EMG below 10 Hz, which a 2nd-order edge at 20 Hz would pass at a few rests."""


@dataclass(frozen=True)
class EmgSettings:
    """The EMG pipeline's parameters; defaults and sources in ``docs/active.md``."""

    band_low_hz: float = 20.0
    """High-pass corner, Hz (De Luca et al. 2010: removes movement artefact)."""
    band_high_hz: float = 450.0
    """Low-pass corner, Hz (SENIAM: surface EMG's power lies below 400-500 Hz)."""
    rms_window_s: float = 0.1
    """RMS window, s (Konrad 2005 gives tens to hundreds of ms by the movement's speed;
    100 ms ours); its delay is half of it."""
    clip_ratio: float = 5.0
    """Rectified samples are clipped at this many baselines (spike rejection; ours)."""
    baseline_s: float = 3.0
    """Rest recorded at the start, s."""
    onset_ratio: float = 3.0
    """Onset threshold, baselines (a multiple of the rest level, as Hodges and Bui's
    mean-plus-SD thresholds on a rest period; 3 is ours, tested on the twin)."""
    offset_ratio: float = 2.0
    """Offset threshold, baselines: below the onset's (hysteresis)."""
    min_on_s: float = 0.15
    """The envelope must stay above onset this long, s: longer than a clipped electrode
    spike keeps a 100 ms RMS over it (the window plus the band-pass's ringing: 0.1 s let
    5 of 18 spikes of 5-20 ms at 200 rests through, 0.15 s none), shorter than an intended
    contraction (ours; Hodges and Bui used 25 ms on a quiet, spike-free recording)."""
    min_off_s: float = 0.05
    """and below offset this long, s."""
    refractory_s: float = 0.5
    """No onset within this long after an offset, s."""
    switch_hold_s: float = 1.5
    """A contraction held this long after its onset is a sustained one (switches), s."""

    def __post_init__(self) -> None:
        require_finite_in_range("band_low_hz", self.band_low_hz, 1.0, 100.0)
        require_finite_in_range("band_high_hz", self.band_high_hz, 100.0, 2000.0)
        require_finite_in_range("rms_window_s", self.rms_window_s, 0.01, 0.5)
        require_finite_in_range("clip_ratio", self.clip_ratio, 2.0, 1000.0)
        require_finite_in_range("baseline_s", self.baseline_s, 0.5, 30.0)
        require_finite_in_range("onset_ratio", self.onset_ratio, 1.2, 50.0)
        require_finite_in_range("offset_ratio", self.offset_ratio, 1.0, self.onset_ratio)
        require_finite_in_range("min_on_s", self.min_on_s, 0.0, 0.5)
        require_finite_in_range("min_off_s", self.min_off_s, 0.0, 1.0)
        require_finite_in_range("refractory_s", self.refractory_s, 0.0, 10.0)
        require_finite_in_range("switch_hold_s", self.switch_hold_s, 0.3, 10.0)


def check_stream(
    rate_hz: float, channels: int, expected_channels: int, settings: EmgSettings
) -> None:
    """Refuse a stream the pipeline cannot filter as stated.

    Raises:
        ParameterError: naming the rate (Hz) or the channel count that is wrong.
    """
    if channels != expected_channels:
        raise ParameterError(
            "channels", f"the EMG stream has {channels} channels; expected {expected_channels}"
        )
    if not math.isfinite(rate_hz) or rate_hz <= 0.0:
        raise ParameterError("rate_hz", "the EMG stream has no regular sampling rate")
    lowest = max(MIN_RATE_HZ, 2.2 * settings.band_high_hz)
    if not lowest <= rate_hz <= MAX_RATE_HZ:
        raise ParameterError(
            "rate_hz",
            f"the EMG stream samples at {rate_hz:g} Hz; expected {lowest:g}-{MAX_RATE_HZ:g} Hz "
            f"for a {settings.band_low_hz:g}-{settings.band_high_hz:g} Hz band-pass",
        )


class EmgEnvelope:
    """Band-pass, rectify, clip and RMS, causal and by chunks, per channel."""

    def __init__(self, rate_hz: float, channels: int, settings: EmgSettings | None = None) -> None:
        self.settings = s = settings or EmgSettings()
        if not 1 <= channels <= MAX_CHANNELS:
            raise ParameterError("channels", f"must be 1-{MAX_CHANNELS}, got {channels}")
        check_stream(rate_hz, channels, channels, s)
        self.rate_hz = float(rate_hz)
        self.channels = channels
        band = [s.band_low_hz, s.band_high_hz]
        self.sos = butter(BUTTER_ORDER, band, btype="bandpass", fs=rate_hz, output="sos")
        self._zi = np.zeros((self.sos.shape[0], 2, channels))  # from silence
        self.window = max(1, round(s.rms_window_s * rate_hz))
        self._tail = np.zeros((self.window, channels))  # the last window of squares
        self.clip: FloatArray | None = None
        """Per channel, the rectified value samples are clipped at; set with the baseline."""

    @property
    def delay_s(self) -> float:
        """The envelope's delay behind the muscle's activity, s: half the RMS window plus
        the band-pass's group delay, averaged over 50-150 Hz (where most EMG power is)."""
        b, a = butter(
            BUTTER_ORDER,
            [self.settings.band_low_hz, self.settings.band_high_hz],
            btype="bandpass",
            fs=self.rate_hz,
        )
        _, gd = group_delay((b, a), w=np.linspace(50.0, 150.0, 21), fs=self.rate_hz)
        return 0.5 * self.window / self.rate_hz + float(np.mean(gd)) / self.rate_hz

    def set_baseline(self, baseline: FloatArray) -> None:
        """Clip rectified samples at ``clip_ratio`` × ``baseline`` from now on."""
        self.clip = self.settings.clip_ratio * np.asarray(baseline, dtype=np.float64)

    def process(self, x: FloatArray) -> FloatArray:
        """The envelope at each sample of a chunk ``(n, channels)``, same units as ``x``."""
        chunk = np.asarray(x, dtype=np.float64).reshape(-1, self.channels)
        if chunk.shape[0] == 0:
            return np.zeros((0, self.channels))
        chunk = np.where(np.isfinite(chunk), chunk, 0.0)  # a dropped sample reads as silence
        y, self._zi = sosfilt(self.sos, chunk, axis=0, zi=self._zi)
        r = np.abs(y)
        if self.clip is not None:
            r = np.minimum(r, self.clip)
        sq = np.concatenate([self._tail, r * r])
        c = np.cumsum(sq, axis=0)
        w = self.window
        sums = c[w:] - c[:-w]  # the window ending at each of the chunk's samples
        self._tail = sq[-w:]
        return np.asarray(np.sqrt(np.maximum(sums / w, 0.0)))


class EmgEvent(NamedTuple):
    kind: Literal["onset", "offset", "sustained"]
    t_s: float


class OnsetDetector:
    """Onset, offset and sustained contraction from an envelope-to-baseline ratio."""

    def __init__(self, settings: EmgSettings | None = None) -> None:
        self.settings = settings or EmgSettings()
        self.active = False
        self._since: float | None = None  # when the ratio crossed the threshold now watched
        self._onset_t = -math.inf
        self._offset_t = -math.inf
        self._sustained = False

    def update(self, t_s: FloatArray, ratio: FloatArray) -> list[EmgEvent]:
        """Feed samples (times s, ratios); the events they complete, in order."""
        s = self.settings
        events: list[EmgEvent] = []
        for t, r in zip(np.asarray(t_s, dtype=float), np.asarray(ratio, dtype=float), strict=True):
            if not self.active:
                if r >= s.onset_ratio and t - self._offset_t >= s.refractory_s:
                    self._since = t if self._since is None else self._since
                    if t - self._since >= s.min_on_s:
                        self.active, self._since = True, None
                        self._onset_t, self._sustained = t, False
                        events.append(EmgEvent("onset", t))
                else:
                    self._since = None
            else:
                if r < s.offset_ratio:
                    self._since = t if self._since is None else self._since
                    if t - self._since >= s.min_off_s:
                        self.active, self._since = False, None
                        self._offset_t = t
                        events.append(EmgEvent("offset", t))
                        continue
                else:
                    self._since = None
                if not self._sustained and t - self._onset_t >= s.switch_hold_s:
                    self._sustained = True
                    events.append(EmgEvent("sustained", t))
        return events


class EmgIntent:
    """The whole pipeline for one stream: baseline first, then events.

    ``update`` takes chunks of raw samples with their times; for the first
    ``baseline_s`` it only records the rest envelope, then it sets the baseline and
    reports events. :attr:`ratio` is the latest envelope-to-baseline ratio (for display).
    """

    def __init__(self, rate_hz: float, channels: int, settings: EmgSettings | None = None) -> None:
        self.settings = settings or EmgSettings()
        self.envelope = EmgEnvelope(rate_hz, channels, self.settings)
        self.detector = OnsetDetector(self.settings)
        self.baseline: FloatArray | None = None
        self._rest: list[FloatArray] = []
        self._rest_t0: float | None = None
        self.ratio = 0.0

    @property
    def ready(self) -> bool:
        """Whether the rest baseline has been recorded."""
        return self.baseline is not None

    def update(self, t_s: FloatArray, x: FloatArray) -> list[EmgEvent]:
        """Feed a chunk: times ``(n,)`` s and raw samples ``(n, channels)``.

        Raises:
            ParameterError: (``baseline``) the rest was flat: no signal on a channel.
        """
        t = np.asarray(t_s, dtype=np.float64).ravel()
        env = self.envelope.process(x)
        if t.size == 0:
            return []
        if self.baseline is None:
            self._rest_t0 = float(t[0]) if self._rest_t0 is None else self._rest_t0
            self._rest.append(env)
            if t[-1] - self._rest_t0 < self.settings.baseline_s:
                return []
            # Skip the filter's first window: it starts from silence, not from rest.
            rest = np.concatenate(self._rest)[self.envelope.window :]
            base = np.median(rest, axis=0) if rest.shape[0] else np.zeros(env.shape[1])
            if not np.all(np.isfinite(base)) or np.any(base <= 1e-12):
                flat = int(np.argmin(np.where(np.isfinite(base), base, -1.0)))
                raise ParameterError(
                    "baseline", f"EMG channel {flat + 1} is flat at rest: is the electrode on?"
                )
            self.baseline = base
            self.envelope.set_baseline(base)
            return []
        ratio = np.max(env / self.baseline, axis=1)
        self.ratio = float(ratio[-1])
        return self.detector.update(t, ratio)


def simulate_emg(
    activation: FloatArray,
    rate_hz: float,
    rng: np.random.Generator,
    rest_rms: float = 10e-6,
    active_rms: float = 100e-6,
) -> FloatArray:
    """A simulated patient's surface EMG, V, ``(n, channels)`` for ``activation`` (n,) or
    (n, channels) in [0, 1].

    Band-limited Gaussian noise (20-450 Hz), amplitude-modulated by the activation: the
    standard model of the surface EMG as a random process whose variance follows the
    muscle's drive (De Luca 1979); ``rest_rms`` at 0, ``rest_rms + active_rms`` at 1.
    """
    act = np.asarray(activation, dtype=np.float64)
    act = act[:, None] if act.ndim == 1 else act
    sos = butter(
        BUTTER_ORDER, [20.0, min(450.0, 0.45 * rate_hz)], btype="bandpass", fs=rate_hz, output="sos"
    )
    noise = sosfilt(sos, rng.standard_normal((act.shape[0] + 200, act.shape[1])), axis=0)[200:]
    noise /= np.std(noise, axis=0, keepdims=True)
    return np.asarray(noise * (rest_rms + active_rms * np.clip(act, 0.0, 1.0)))
