"""Mirror mode in the control loop: the healthy hand's live angles as the desired trajectory.

:class:`MirrorTrajectory` is a *live* trajectory (:attr:`Trajectory.live`): each
period the loop asks it for the setpoint, and it

1. pulls every sample that arrived from its :class:`~hardware.takes.AngleSource`
   (an LSL stream, a second glove), without blocking;
2. smooths them with a filter of stated delay (:class:`~pamcore.mirror.LowPassFilter`);
   a finger reading NaN keeps its previous value;
3. maps the healthy hand's range onto the affected hand's measured range, never
   beyond it (:class:`~pamcore.mirror.MirrorMapping`);
4. limits how fast the setpoint may move (``max_rate_rad_s``), so no source, not
   even one that jumps, asks for a sudden movement;
5. when the source goes quiet, follows :class:`DropoutPolicy`: hold the last
   setpoint, then ramp back to rest, then pause the session; each step is a
   non-latching safety notice (stored with the session) and so is the source's return.

Everything here runs in the control loop's process, so a sample reaches the setpoint
in the period after it arrives: the latency is the loop period plus the filter's delay.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from hardware.clock import Clock
from hardware.config import NiDaqGloveConfig, SerialGloveConfig, SimulatedGloveConfig, make_driver
from hardware.errors import HardwareError
from hardware.safety import Alarm
from hardware.takes import AngleSource, GloveAngleSource, LslAngleSource
from pamcore.exceptions import ParameterError, require_finite_in_range
from pamcore.mirror import LowPassFilter, MirrorMapping
from pamcore.model import FloatArray
from pamcore.parameters import N_FINGERS
from pamcore.trajectories import Evaluation, Trajectory

log = logging.getLogger(__name__)

Notify = Callable[[Alarm, str], object]


@dataclass(frozen=True)
class DropoutPolicy:
    """What a silent source leads to, by how long it has been silent, s."""

    hold_after_s: float = 0.25
    """No sample for this long: hold the last setpoint."""
    ramp_after_s: float = 1.0
    """Still nothing: ramp the setpoint back to rest, over ``ramp_s``."""
    ramp_s: float = 2.0
    """Then, at rest, the session pauses (vented) until a person resumes it."""

    def __post_init__(self) -> None:
        require_finite_in_range("hold_after_s", self.hold_after_s, 0.0, 10.0, low_inclusive=False)
        require_finite_in_range("ramp_after_s", self.ramp_after_s, self.hold_after_s, 60.0)
        require_finite_in_range("ramp_s", self.ramp_s, 0.0, 30.0, low_inclusive=False)


@dataclass(frozen=True)
class LslSourceSpec:
    """A Lab Streaming Layer stream, by name or type (``docs/mirror.md``)."""

    kind: Literal["lsl"] = "lsl"
    name: str | None = None
    stream_type: str | None = None
    timeout_s: float = 2.0


@dataclass(frozen=True)
class GloveSourceSpec:
    """A second glove on the healthy hand, read for its sensors only."""

    driver: SimulatedGloveConfig | SerialGloveConfig | NiDaqGloveConfig
    kind: Literal["glove"] = "glove"


@dataclass(frozen=True)
class MirrorSpec:
    """A live mirror session, picklable, built in the loop's process."""

    source: LslSourceSpec | GloveSourceSpec
    mapping: MirrorMapping
    cutoff_hz: float = 4.0
    policy: DropoutPolicy = field(default_factory=DropoutPolicy)
    max_rate_rad_s: float = 3.0


def open_source(spec: LslSourceSpec | GloveSourceSpec) -> AngleSource:
    """Connect the source a spec names.

    Raises:
        HardwareError: (``SourceError``) it cannot be found or has the wrong layout.
    """
    if isinstance(spec, LslSourceSpec):
        return LslAngleSource(
            name=spec.name, stream_type=spec.stream_type, timeout_s=spec.timeout_s
        )
    return GloveAngleSource(make_driver(spec.driver))


def _min_jerk(tau: float) -> float:
    t = min(max(tau, 0.0), 1.0)
    return t**3 * (10.0 - 15.0 * t + 6.0 * t * t)


class MirrorTrajectory(Trajectory):
    """The affected hand's setpoint from a live source of the healthy hand's angles."""

    live = True

    def __init__(
        self,
        source: AngleSource,
        mapping: MirrorMapping,
        clock: Clock,
        cutoff_hz: float = 4.0,
        policy: DropoutPolicy | None = None,
        max_rate_rad_s: float = 3.0,
        notify: Notify | None = None,
        pause: Callable[[], None] | None = None,
    ) -> None:
        require_finite_in_range("max_rate_rad_s", max_rate_rad_s, 0.0, 20.0, low_inclusive=False)
        self.source = source
        self.mapping = mapping
        self.clock = clock
        self.filter = LowPassFilter(cutoff_hz)
        self.policy = policy or DropoutPolicy()
        self.max_rate_rad_s = max_rate_rad_s
        self.notify = notify or (lambda alarm, message: log.info("%s: %s", alarm, message))
        self.pause = pause
        self.state: Literal["live", "hold", "ramp", "rest"] = "live"
        self._filtered: FloatArray | None = None
        self._last_t: float | None = None
        self._last_seen = clock.now()
        self._target = np.zeros(N_FINGERS)
        self._setpoint = np.zeros(N_FINGERS)
        self._ramp_from = np.zeros(N_FINGERS)
        self._ramp_t0 = 0.0
        self._last_eval: float | None = None
        self._lost: str | None = None

    @property
    def delay_s(self) -> float:
        """The smoothing filter's delay: how far the setpoint lags a slow movement."""
        return self.filter.delay_s

    def _take_in(self, now: float) -> None:
        try:
            samples = self.source.pull()
        except HardwareError as exc:
            if self._lost is None:
                self._lost = str(exc)
                self.notify(Alarm.SOURCE_HOLD, f"the healthy hand's source failed: {exc}")
            return
        for t, angles in samples:
            x = np.asarray(angles, dtype=np.float64)
            if self._filtered is None:
                x = np.nan_to_num(x, nan=0.0)
                self.filter.reset()
                self._filtered = self.filter.step(x, 1e-3)
            else:
                x = np.where(np.isfinite(x), x, self._filtered)  # a missing finger holds
                dt = 0.01 if self._last_t is None else min(max(t - self._last_t, 1e-4), 0.1)
                self._filtered = self.filter.step(x, dt)
            self._last_t = t
        if samples:
            self._last_seen = now
            self._lost = None
            assert self._filtered is not None
            self._target = self.mapping.map(self._filtered)
            if self.state != "live":
                self.notify(Alarm.SOURCE_BACK, "the healthy hand's source is back; following it")
                self.state = "live"

    def _follow_policy(self, now: float) -> None:
        silent = now - self._last_seen
        pol = self.policy
        if self.state == "live" and silent > pol.hold_after_s:
            self.state = "hold"
            self._target = self._setpoint.copy()
            self.notify(
                Alarm.SOURCE_HOLD, f"no sample from the healthy hand for {silent:.2f} s: holding"
            )
        if self.state == "hold" and silent > pol.ramp_after_s:
            self.state = "ramp"
            self._ramp_from = self._setpoint.copy()
            self._ramp_t0 = now
            self.notify(
                Alarm.SOURCE_RAMP,
                f"no sample for {silent:.2f} s: back to rest over {pol.ramp_s:g} s",
            )
        if self.state == "ramp":
            tau = (now - self._ramp_t0) / pol.ramp_s
            self._target = self._ramp_from * (1.0 - _min_jerk(tau))
            if tau >= 1.0:
                self.state = "rest"
                self._target = np.zeros(N_FINGERS)
                self.notify(Alarm.SOURCE_PAUSE, "the healthy hand is gone: session paused")
                if self.pause is not None:
                    self.pause()

    def evaluate(self, t_s: FloatArray) -> Evaluation:
        """The setpoint now (``t_s`` is one period's time; the source sets the pace)."""
        if np.size(t_s) != 1:
            raise ParameterError("t_s", "a live trajectory is evaluated one period at a time")
        now = self.clock.now()
        dt = 0.01 if self._last_eval is None else min(max(now - self._last_eval, 1e-4), 0.1)
        self._last_eval = now
        self._take_in(now)
        self._follow_policy(now)
        step = np.clip(
            self._target - self._setpoint, -self.max_rate_rad_s * dt, self.max_rate_rad_s * dt
        )
        self._setpoint = self._setpoint + step
        # Acceleration is taken as zero: differentiating a live signal twice amplifies
        # its noise into the controller's Eq. (36) feed-forward term.
        velocity = (step / dt)[None, :]
        return self._setpoint[None, :].copy(), velocity, np.zeros((1, N_FINGERS))
