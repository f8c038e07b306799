"""Active assist-as-needed training in the control loop (``docs/active.md``).

:class:`ActiveTrajectory` is a *live* trajectory that also watches the hand: each period
the loop gives it the frame's angles (:meth:`ActiveTrajectory.observe`), asks it for the
setpoint, and holds the controller's command under :attr:`ActiveTrajectory.limit_a_kpa`
and :attr:`ActiveTrajectory.limit_b_kpa` before the safety supervisor sees it. A repetition goes

``waiting`` → ``moving`` → ``holding`` → ``releasing`` → ``waiting`` …

* **waiting**: the glove is vented and the setpoint follows the hand, so the
  patient moves freely and the controller winds nothing up. The patient is cued to close
  the hand. Intention starts the movement: a trained finger moved towards the target by
  ``flex_threshold_rad`` (``intent="flex"``), or an EMG onset (``intent="emg"``). With
  none within ``start_after_s`` the glove starts the movement itself; the repetition says
  so and is scored a full miss (shortfall 1, whatever the glove reached: the patient did
  none of it), so a patient who cannot start is fully assisted.
* **moving**: a minimum-jerk setpoint from where the hand is to the target in
  ``movement_s``; the tracking controller commands what the finger still needs (its
  feedback falls as the patient moves the finger themselves), and chamber A may rise to
  at most the assistance level ``a`` × the full-assistance pressure
  (:func:`~pamcore.assistance.full_assistance_kpa`): the glove adds what the patient
  lacks, up to how much they have lacked before. Chamber B stays vented: the glove helps
  the grasp and never pulls against it. At the deadline the shortfall is measured and the
  level updated (:class:`~pamcore.assistance.AssistanceLaw`).
* **holding**: the grasp is held at the target (same ceiling) for ``hold_s``; with EMG, a
  *sustained* contraction (``switch_hold_s``) releases it sooner: EMG mode switching.
* **releasing**: back to rest in ``movement_s``, fully assisted through chamber B (no
  ceiling); chamber A's ceiling falls from the grasp's to zero along the release, so the
  glove can ease the finger down but never push it back into flexion against a patient
  who opens faster; the extensors of a hemiparetic hand are the weaker side, and the
  release is not scored.
* In every phase a finger the patient pushes against (it stays ``yield_rule.margin_rad``
  behind where the measured pressures alone would hold it, for ``yield_rule.hold_s``:
  :func:`~pamcore.assistance.resistance_rad`) is vented until the next movement, and
  named (``patient_resists``): the glove yields to a co-contraction or a spasm rather
  than fight it.

An EMG stream that stops (nothing for ``silence_s``), or a flat baseline, pauses the
session (vented, ``source_pause``, resumable); the movement under way is abandoned, not
scored, and the repetition starts over on resume.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from hardware.clock import Clock
from hardware.emg import EmgSourceSpec, LslEmgSource
from hardware.errors import HardwareError
from hardware.safety import Alarm
from pamcore.assistance import (
    AssistanceLaw,
    YieldRule,
    full_assistance_kpa,
    resistance_rad,
    shortfall,
)
from pamcore.calibration import calibrate_finger_load
from pamcore.controllers import ControllerSetup
from pamcore.emg import EmgIntent
from pamcore.exceptions import ParameterError, require_finite_in_range
from pamcore.model import FloatArray, PamModel
from pamcore.parameters import FINGERS, N_FINGERS
from pamcore.tracking import desired_samples
from pamcore.trajectories import Evaluation, PassiveTrajectory, Trajectory

log = logging.getLogger(__name__)

Phase = Literal["baseline", "waiting", "moving", "holding", "releasing", "done"]
Intent = Literal["flex", "emg"]
Notify = Callable[[Alarm, str, int | None], object]

RELEASE_BAND_RAD = 0.05
"""How far a patient may open ahead of the release's setpoint before it follows them: ten
times the flex sensors' noise, so a still finger's noise does not move the setpoint.

The setpoint only falls along the release (it is the least of the minimum-jerk path, each
reading plus the band, and itself a period before): followed up and down, it carried each
reading's noise, and the error (setpoint less the next reading) the difference of two,
√2 times the sensor's noise, which on gloves with noisy flex sensors (the robustness
family's, up to 0.024 rad) read as oscillation above 1 Hz in 12 of 32 active sessions.
Falling only, it follows the lowest readings without lag, and the error's noise is the
sensor's own. A low pass of the readings instead would have cost a lag, and the lag a
swing of error at every brisk opening (0.045 rad RMS above 1 Hz at 0.1 N·m, 0.026
without)."""
SCORE_WINDOW_S = 0.05
"""The reached angle is the mean of the last this-many seconds before the deadline: one
frame's sensor noise should not decide a success."""


@dataclass(frozen=True)
class ActiveSpec:
    """An active session's plan (picklable; built in the loop's process)."""

    target_rad: FloatArray
    """Per finger, the flexion to reach, rad; 0 for a finger not trained."""
    repetitions: int
    movement_s: float = 3.0
    hold_s: float = 2.0
    start_after_s: float = 10.0
    flex_threshold_rad: float = 0.08
    intent: Intent = "flex"
    emg: EmgSourceSpec | None = None
    law: AssistanceLaw = field(default_factory=AssistanceLaw)
    full_kpa: FloatArray | None = None
    """Chamber A's ceiling at assistance 1, per finger, kPa (``full_assistance_kpa``)."""
    model: PamModel | None = None
    """The glove's static model, to tell a patient pushing back (``resistance_rad``);
    ``None``: the glove never yields."""
    yield_rule: YieldRule = field(default_factory=YieldRule)

    def __post_init__(self) -> None:
        target = np.asarray(self.target_rad, dtype=np.float64)
        if target.shape != (N_FINGERS,) or not np.all(np.isfinite(target)) or np.any(target < 0):
            raise ParameterError("target_rad", f"needs {N_FINGERS} finite angles >= 0, rad")
        if not np.any(target > 0.0):
            raise ParameterError("target_rad", "no finger has a target")
        require_finite_in_range("movement_s", self.movement_s, 0.5, 30.0)
        require_finite_in_range("hold_s", self.hold_s, 0.0, 120.0)
        require_finite_in_range("start_after_s", self.start_after_s, 1.0, 600.0)
        require_finite_in_range("flex_threshold_rad", self.flex_threshold_rad, 0.01, 0.5)
        if self.intent == "emg" and self.emg is None:
            raise ParameterError("emg", "EMG intention needs an EMG stream")
        full = np.asarray(self.full_kpa if self.full_kpa is not None else np.zeros(0))
        if full.shape != (N_FINGERS,) or not np.all(np.isfinite(full)) or np.any(full < 0):
            raise ParameterError("full_kpa", f"needs {N_FINGERS} finite pressures >= 0, kPa")

    @classmethod
    def on_model(
        cls, model: PamModel, target_rad: FloatArray, repetitions: int, **kw: Any
    ) -> ActiveSpec:
        """A plan whose full assistance, and whose rule for a patient pushing back, come
        from ``model``, the glove's static model (the controller's own)."""
        target = np.asarray(target_rad, dtype=np.float64)
        return cls(
            target,
            repetitions,
            full_kpa=full_assistance_kpa(model, target),
            model=model,
            **kw,
        )

    def controller_setup(
        self,
        model: PamModel,
        flexion_rad: FloatArray,
        extension_rad: FloatArray,
        nodes: int = 10,
        seed: int = 0,
    ) -> tuple[ControllerSetup, PassiveTrajectory]:
        """The tracking controller's set-up for this plan, and the trajectory its RBF
        centres are placed on: they cover the movement, as a passive session's to the
        target would."""
        centres = PassiveTrajectory(peak_rad=self.target_rad, period_s=2.0 * self.movement_s + 1.0)
        setup = ControllerSetup(
            model,
            desired_samples(centres, 0.01),
            nodes=nodes,
            seed=seed,
            flexion_rad=flexion_rad,
            extension_rad=extension_rad,
        )
        return setup, centres

    @property
    def trained(self) -> np.ndarray:
        return np.asarray(self.target_rad) > 0.0


@dataclass(frozen=True)
class RepetitionResult:
    """One scored repetition; arrays per finger ``(5,)`` (untrained fingers: level 0)."""

    index: int
    """1-based."""
    level: FloatArray
    """The assistance level the movement had, 0-1."""
    next_level: FloatArray
    reached_rad: FloatArray
    """The angle at the deadline, rad."""
    target_rad: FloatArray
    shortfall: FloatArray
    """What was missing of the movement at the deadline, 0-1, as the law scored it (1 for
    a movement the glove started)."""
    success: np.ndarray
    initiated_by: Literal["patient", "glove"]
    t_s: float
    """Session time of the deadline, s."""


@dataclass(frozen=True)
class ActiveStatus:
    """What a loop sample tells of the training (biofeedback, the live plot, storage)."""

    phase: Phase
    repetitions: int
    """Scored so far."""
    successes: int
    """Repetitions in which every trained finger reached the target."""
    level: FloatArray
    """The assistance level now (the next movement's while waiting), per finger, 0-1."""
    target_rad: FloatArray
    emg_ratio: float | None
    """The EMG envelope in rest baselines, or ``None`` (flex intention, or no baseline yet)."""
    last: RepetitionResult | None


def _log_notice(alarm: Alarm, message: str, finger: int | None) -> None:
    log.info("%s: %s", alarm, message)


def min_jerk(tau: float) -> float:
    """The minimum-jerk blend 0 → 1 at τ ∈ [0, 1] (clipped)."""
    return min_jerk3(tau)[0]


def min_jerk3(tau: float) -> tuple[float, float, float]:
    """The blend and its first two τ-derivatives."""
    t = min(max(tau, 0.0), 1.0)
    return (
        t**3 * (10.0 - 15.0 * t + 6.0 * t * t),
        30.0 * t * t * (1.0 - t) ** 2,
        60.0 * t * (1.0 - t) * (1.0 - 2.0 * t),
    )


class ActiveTrajectory(Trajectory):
    """The setpoint and the glove's share of the command, from the patient's intention."""

    live = True

    def __init__(
        self,
        spec: ActiveSpec,
        clock: Clock,
        emg: LslEmgSource | None = None,
        notify: Notify | None = None,
        pause: Callable[[], None] | None = None,
    ) -> None:
        self.spec = spec
        self.clock = clock
        self.emg = emg
        self.notify: Notify = notify or _log_notice
        self.pause = pause
        self.trained = spec.trained
        self.target = np.where(self.trained, spec.target_rad, 0.0)
        self.level = np.where(self.trained, spec.law.start(), 0.0)
        self.intent: EmgIntent | None = None
        if emg is not None:
            assert spec.emg is not None
            self.intent = EmgIntent(emg.rate_hz, emg.channels, spec.emg.settings)
        self.phase: Phase = "baseline" if emg is not None else "waiting"
        self.repetitions = 0
        self.successes = 0
        self.last: RepetitionResult | None = None
        self.limit_a_kpa = np.zeros(N_FINGERS)
        """The most chamber A may be commanded now, per finger, kPa (inf: no ceiling)."""
        self.limit_b_kpa = np.zeros(N_FINGERS)
        self.assistance = np.zeros(N_FINGERS)
        """The assistance in effect now, per finger, 0-1 (1 releasing, 0 vented)."""
        self.cue = np.zeros(N_FINGERS)
        """What the patient is asked to do now: +1 close, −1 open, 0 relax (per finger)."""
        self.restart = False
        """Set when a movement begins: the controller starts over (read and cleared by the loop)."""
        self._angles = np.zeros(N_FINGERS)
        self._seen = False
        self._t0 = clock.now()
        self._phase_t0 = self._t0
        self._from = np.zeros(N_FINGERS)
        self._to = np.zeros(N_FINGERS)
        self._released = np.full(N_FINGERS, np.inf)
        """The release's setpoint a period before: it only falls."""
        self._wait_rest = np.zeros(N_FINGERS)
        self._initiated: Literal["patient", "glove"] = "glove"
        self._recent: list[FloatArray] = []
        self._emg_seen = self._t0
        self._emg_paused = False
        self._sustained = False
        self._onset = False
        self.level_held = self.level.copy()
        """The level the grasp was held at: the release eases chamber A down from it."""
        self.yielded = np.zeros(N_FINGERS, dtype=bool)
        """Fingers vented for the rest of this repetition: the patient pushed against them."""
        self._load = None if spec.model is None else calibrate_finger_load(spec.model)
        self._over_since = np.full(N_FINGERS, np.nan)
        self._setpoint = np.zeros(N_FINGERS)
        """The setpoint last handed to the loop, rad (the yield rule compares the next frame
        with it)."""

    @property
    def finished(self) -> bool:
        return self.phase == "done"

    def status(self) -> ActiveStatus:
        ratio = None if self.intent is None or not self.intent.ready else self.intent.ratio
        return ActiveStatus(
            self.phase,
            self.repetitions,
            self.successes,
            self.level.copy(),
            self.target.copy(),
            ratio,
            self.last,
        )

    # -- input ----------------------------------------------------------------------

    def observe(self, angles_rad: FloatArray, pressure_kpa: FloatArray | None = None) -> None:
        """The frame's angles (rad, ``(5,)``; NaN for a finger not read) and chamber
        pressures (kPa, ``(5, 2)``: a patient pushing against the glove is told by them)."""
        a = np.asarray(angles_rad, dtype=np.float64)
        self._angles = np.where(np.isfinite(a), a, self._angles)
        if not self._seen:
            self._seen = True
            self._wait_rest = self._angles.copy()
        if self.phase == "moving":
            self._recent.append(self._angles.copy())
        if pressure_kpa is not None and self.phase in ("moving", "holding", "releasing"):
            self._watch_resistance(a, np.asarray(pressure_kpa, dtype=np.float64))

    def _watch_resistance(self, angles: FloatArray, pressure: FloatArray) -> None:
        """Vent a finger the patient has pushed against for ``yield_rule.hold_s``: the
        glove yields rather than fights a co-contraction or a spasm."""
        if self.spec.model is None or self._load is None:
            return
        rule = self.spec.yield_rule
        r, push = resistance_rad(self.spec.model, self._load, angles, pressure)
        now = self.clock.now()
        behind = (self._setpoint - angles) * push >= rule.behind_setpoint_rad
        over = self.trained & ~self.yielded & np.isfinite(r) & (r > rule.margin_rad) & behind
        self._over_since = np.where(over, np.fmin(self._over_since, now), np.nan)
        for i in np.flatnonzero(over & (now - self._over_since >= rule.hold_s)):
            self.yielded[i] = True
            self.notify(
                Alarm.PATIENT_RESISTS,
                f"{FINGERS[i]}: pushing against the glove ({r[i]:.2f} rad behind where "
                f"{pressure[i, 0]:.0f}/{pressure[i, 1]:.0f} kPa would hold it): that finger "
                "vented until the next movement",
                int(i),
            )

    def _take_emg(self, now: float) -> None:
        """Pull the EMG that arrived and turn it into onset / sustained flags."""
        if self.emg is None or self.intent is None or self._emg_paused:
            return
        try:
            t, x = self.emg.pull()
        except HardwareError as exc:
            self._lose_emg(f"the EMG stream failed: {exc}")
            return
        if t.size:
            self._emg_seen = now
            try:
                events = self.intent.update(t, x)
            except ParameterError as exc:
                self._lose_emg(f"EMG baseline: {exc.problem}")
                return
            for ev in events:
                self._onset |= ev.kind == "onset"
                self._sustained |= ev.kind == "sustained"
            if self.phase == "baseline" and self.intent.ready:
                self._enter("waiting", now)
        elif now - self._emg_seen > self.spec.emg.silence_s:  # type: ignore[union-attr]
            self._lose_emg(f"no EMG sample for {now - self._emg_seen:.2f} s: the stream stopped")

    def _lose_emg(self, why: str) -> None:
        self._emg_paused = True
        self.notify(Alarm.SOURCE_PAUSE, f"{why}; session paused, glove vented", None)
        if self.phase in ("moving", "holding", "releasing"):
            self._enter("waiting", self.clock.now())  # abandoned, not scored
        if self.pause is not None:
            self.pause()

    def start(self) -> None:
        """The loop's first tracking period (the loop calls this): the plan's clock starts
        here, not when the plan was built. The loop process's warm-up comes in between, and
        on a cold compile cache (a new install) it takes seconds: counted, they used up the
        patient's wait for the first repetition, and the glove started it."""
        self._t0 = self.clock.now()
        self.resumed()

    def resumed(self) -> None:
        """The session goes on after a pause (the loop calls this in its first period after
        one): what the EMG sent meanwhile is dropped, and the repetition under way, if any,
        starts over from a fresh wait, unscored."""
        now = self.clock.now()
        if self.emg is not None:
            with contextlib.suppress(HardwareError):  # a lost stream: the next pull says so
                self.emg.pull()
        self._emg_paused = False
        self._emg_seen = now
        if self.phase not in ("baseline", "done"):
            self._enter("waiting", now)

    # -- the plan ---------------------------------------------------------------------

    def _enter(self, phase: Phase, now: float) -> None:
        self.phase = phase
        self._phase_t0 = now
        self._onset = self._sustained = False
        self._from = self._angles.copy()
        if phase == "waiting":
            self._wait_rest = self._angles.copy()
        elif phase == "moving":
            self._to = self.target.copy()
            self._recent = []
            self.restart = True
            self.yielded[:] = False
            self._over_since[:] = np.nan
        elif phase == "releasing":
            self._to = np.zeros(N_FINGERS)
            self._released[:] = np.inf
            self.level_held = self.last.level if self.last is not None else self.level

    def _intended(self, now: float) -> bool:
        if self.spec.intent == "emg":
            return self._onset
        moved = (self._angles - self._wait_rest) * np.sign(self.target - self._wait_rest)
        return bool(np.any(self.trained & (moved >= self.spec.flex_threshold_rad)))

    def _score(self, now: float) -> None:
        recent = self._recent[-max(1, round(SCORE_WINDOW_S / 0.01)) :] or [self._angles]
        reached = np.mean(recent, axis=0)
        short = np.where(self.trained, shortfall(reached, self._from, self.target), 0.0)
        if self._initiated == "glove":
            # The glove started it: the patient did none of it, whatever the glove reached.
            short = self.trained.astype(np.float64)
        law = self.spec.law
        ok = (law.succeeded(short) & ~self.yielded) | ~self.trained
        # A finger the patient pushed against keeps its level: resisting is not lacking.
        learnt = np.where(self.yielded, self.level, law.next_level(self.level, short))
        nxt = np.where(self.trained, learnt, 0.0)
        self.repetitions += 1
        self.successes += int(np.all(ok))
        self.last = RepetitionResult(
            self.repetitions,
            self.level.copy(),
            nxt,
            reached,
            self.target.copy(),
            short,
            ok,
            self._initiated,
            now - self._t0,
        )
        self.level = nxt

    def _advance(self, now: float) -> None:
        s = self.spec
        held = now - self._phase_t0
        if self.phase == "waiting":
            if self.repetitions >= s.repetitions:
                self.phase = "done"
            elif not self._emg_paused and self._intended(now):
                self._initiated = "patient"
                self._enter("moving", now)
            elif held >= s.start_after_s:
                self._initiated = "glove"
                self._enter("moving", now)
        elif self.phase == "moving" and held >= s.movement_s:
            self._score(now)
            self._enter("holding", now)
        elif self.phase == "holding" and (held >= s.hold_s or self._sustained):
            if self._sustained:
                log.info("sustained contraction: switching from grasp to release")
            self._enter("releasing", now)
        elif self.phase == "releasing" and held >= s.movement_s:
            self._enter("waiting", now)

    def evaluate(self, t_s: FloatArray) -> Evaluation:
        """The setpoint now (``t_s`` is one period's time; the patient sets the pace)."""
        if np.size(t_s) != 1:
            raise ParameterError("t_s", "a live trajectory is evaluated one period at a time")
        now = self.clock.now()
        self._take_emg(now)
        if self.phase != "baseline":
            self._advance(now)
        zero = np.zeros(N_FINGERS)
        trained = self.trained
        full = np.asarray(self.spec.full_kpa)
        if self.phase in ("moving", "releasing"):
            tau = (now - self._phase_t0) / self.spec.movement_s
            s, ds, dds = min_jerk3(tau)
            span = self._to - self._from
            pos = np.where(trained, self._from + span * s, self._angles)
            if self.phase == "releasing":
                # A patient opening faster than the setpoint takes it with them (beyond a
                # band wider than the sensors' noise): the glove does not hold them back.
                # It only falls: followed back up, it would carry each reading's noise.
                pos = np.minimum(np.minimum(pos, self._angles + RELEASE_BAND_RAD), self._released)
                self._released = np.where(trained, pos, np.inf)
            vel = np.where(trained, span * ds / self.spec.movement_s, 0.0)
            acc = np.where(trained, span * dds / self.spec.movement_s**2, 0.0)
        elif self.phase == "holding":
            pos, vel, acc = np.where(trained, self.target, self._angles), zero, zero
        else:  # baseline, waiting, done: vented, the setpoint follows the hand
            pos, vel, acc = self._angles.copy(), zero, zero
        grasp = self.phase in ("moving", "holding")
        if grasp:
            self.assistance = np.where(trained, self.level, 0.0)
            self.limit_a_kpa, self.limit_b_kpa = self.assistance * full, zero
        elif self.phase == "releasing":
            # Chamber A may only ease the grasp's ceiling down along the release, never
            # push more: a patient who opens faster than the setpoint is braked less and
            # less, not fought (and past the yield rule, not at all). B fully assists.
            self.assistance = trained.astype(np.float64)
            left = 1.0 - min_jerk((now - self._phase_t0) / self.spec.movement_s)
            self.limit_a_kpa = np.where(trained, self.level_held * full * left, 0.0)
            self.limit_b_kpa = np.where(trained, np.inf, 0.0)
        else:
            self.assistance = self.limit_a_kpa = self.limit_b_kpa = zero
        if self._emg_paused:
            self.assistance = self.limit_a_kpa = self.limit_b_kpa = zero
        if np.any(self.yielded):
            # A vented finger is the patient's: the setpoint follows it, as while waiting.
            pos = np.where(self.yielded, self._angles, pos)
            vel = np.where(self.yielded, 0.0, vel)
            acc = np.where(self.yielded, 0.0, acc)
            self.assistance = np.where(self.yielded, 0.0, self.assistance)
            self.limit_a_kpa = np.where(self.yielded, 0.0, self.limit_a_kpa)
            self.limit_b_kpa = np.where(self.yielded, 0.0, self.limit_b_kpa)
        cue = 1.0 if grasp or self.phase == "waiting" else -1.0 if self.phase == "releasing" else 0
        self.cue = np.where(trained, cue, 0.0)
        self._setpoint = pos
        return pos[None, :], vel[None, :], acc[None, :]
