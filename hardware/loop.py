"""The real-time control loop: read frame → controller → safety supervisor → driver.

A dedicated thread (never the web server's event loop), 100 Hz by default and
up to 1 kHz, scheduled against absolute deadlines ``t0 + k·period`` so it does
not drift. A period that starts late by more than one period counts its
deadlines as missed, and the loop skips ahead rather than bursting to catch
up. Each period's :class:`LoopSample` goes to every subscriber without waiting
for any (:mod:`hardware.broadcast`).
"""

from __future__ import annotations

import math
import threading
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from hardware.active import ActiveStatus, ActiveTrajectory
from hardware.broadcast import Broadcast
from hardware.clock import Clock, MonotonicClock
from hardware.driver import GloveDriver, SensorFrame, SupervisedCommand
from hardware.errors import HardwareError
from hardware.hand_identification import StartupIdentification
from hardware.priority import realtime_priority
from hardware.safety import SafetySupervisor
from pamcore.controllers import Controller
from pamcore.exceptions import require_finite_in_range
from pamcore.model import FloatArray
from pamcore.parameters import N_FINGERS
from pamcore.simulation import VELOCITY_FILTER_S, estimate_velocity
from pamcore.trajectories import Trajectory

MIN_PERIOD_S = 0.001
MAX_PERIOD_S = 0.1
TRAJECTORY_BLOCK = 1000
"""Periods of desired trajectory evaluated at once: one numpy call per block, not per period."""


Action = Literal["flex", "relax", "extend"]


@dataclass(frozen=True)
class Instruction:
    """What the patient is asked to do now, for the screen they read it from
    (``hardware.protocol_run.ProtocolStep``; the live console shows it)."""

    test: str
    """The measurement running ("active_range")."""
    action: Action | None = None
    """What the patient does; ``None`` where they only stay relaxed while the glove moves."""
    remaining_s: float | None = None
    """Seconds left in this part of the test (pauses not counted); ``None`` where the
    glove decides when it ends."""


@dataclass(frozen=True)
class LoopSample:
    """What happened in one period; angles rad, pressures kPa, times s."""

    sequence: int
    t_s: float
    desired_rad: FloatArray
    measured_rad: FloatArray
    error_rad: FloatArray
    command_a_kpa: FloatArray
    command_b_kpa: FloatArray
    pressure_kpa: FloatArray
    safety_state: str
    late_s: float
    tracking: bool
    """The supervisor sent the tracking controller's command this period. False while
    paused, faulted, vented, with the link lost, or while the hand is being identified at
    the start (``startup``); statistics count only the periods where it is true."""
    clock_s: float = 0.0
    """When the sample was made, on the loop's clock (``time.perf_counter`` in real time,
    which is CLOCK_MONOTONIC: comparable across processes, for latency measurements)."""
    progress: float | None = None
    """How much of the planned run is done, 0-1 (pauses not counted); ``None`` for a run
    without a planned end."""
    assistance: FloatArray | None = None
    """Active training: the assistance level in effect, per finger, 0-1 (chamber A's
    ceiling in shares of full assistance; 1 while releasing, 0 vented)."""
    active: ActiveStatus | None = None
    """Active training: phase, repetitions, assistance levels, the last repetition."""
    instruction: Instruction | None = None
    """A measurement protocol's instruction to the patient this period, if any."""


@dataclass(frozen=True)
class LoopTiming:
    """Lateness of each period's start against its deadline, s, and missed deadlines."""

    periods: int
    missed: int
    p50_s: float
    p99_s: float
    max_s: float


class PeriodicLoop(ABC):
    """A glove and its supervisor, one :meth:`tick` per period against absolute deadlines:
    the timing, pausing, stopping and publishing every loop shares. :class:`ControlLoop`
    tracks a trajectory with a controller; ``hardware.protocol_run.ProtocolRun`` runs a
    measurement protocol."""

    def __init__(
        self,
        driver: GloveDriver,
        supervisor: SafetySupervisor,
        period_s: float = 0.01,
        clock: Clock | None = None,
    ) -> None:
        require_finite_in_range("period_s", period_s, MIN_PERIOD_S, MAX_PERIOD_S)
        self.driver = driver
        self.supervisor = supervisor
        self.period_s = period_s
        self.clock = clock or MonotonicClock()
        self.samples: Broadcast[LoopSample] = Broadcast()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._late: list[float] = []
        self._missed = 0
        self._sequence = 0
        self._t0 = 0.0
        self._pause = threading.Event()
        self._end_s = math.inf

    # -- running ----------------------------------------------------------------

    def start(self) -> None:
        """Warm up (:meth:`warm_up`), then run in a thread of its own until :meth:`stop`."""
        if self._thread is not None:
            raise RuntimeError("the control loop is already running")
        self.warm_up()  # a cold compile cache would make the first period seconds late
        self._stop.clear()
        self._thread = threading.Thread(
            target=self.run, kwargs={"watchdog": True}, name="control-loop", daemon=True
        )
        self._thread.start()

    def request_stop(self) -> None:
        """Ask :meth:`run` to return after the current period (safe from any thread)."""
        self._stop.set()

    def stop(self) -> None:
        """Stop the thread and vent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        self.supervisor.stop_watchdog()
        self.supervisor.vent()

    def pause(self) -> None:
        """Vent and hold the trajectory where it is, until :meth:`resume` (any thread).

        Not a fault: nothing latches. Frames are still read and checked, so a
        fault while paused is still caught.
        """
        self._pause.set()

    def resume(self) -> None:
        """Go on from where :meth:`pause` held the trajectory; pressures rise from zero
        under the supervisor's rate limit, and the controller starts over."""
        self._pause.clear()

    @property
    def paused(self) -> bool:
        return self._pause.is_set()

    @abstractmethod
    def warm_up(self) -> None:
        """Compile and cache what the first period would, without commanding anything."""

    @abstractmethod
    def tick(self, k: int, late_s: float = 0.0) -> LoopSample:
        """Period ``k``: read, check, command, publish."""

    def run(self, duration_s: float | None = None, watchdog: bool = False) -> None:
        """Run in this thread, for ``duration_s`` of trajectory time or until :meth:`stop`.

        Paused periods do not count towards ``duration_s``.

        With ``watchdog``, the supervisor's watchdog thread starts after the first
        period. With a real-time clock the thread asks for real-time scheduling
        (SCHED_FIFO) where the system allows it, so other programs cannot delay it.
        """
        if isinstance(self.clock, MonotonicClock):
            with realtime_priority():
                self._run(duration_s, watchdog)
        else:
            self._run(duration_s, watchdog)

    def _done_periods(self, k: int) -> int:
        """Periods of the run done by period ``k`` (pauses not counted)."""
        return k

    def _finished(self) -> bool:
        """The run has ended by itself before its planned length (an active session's
        repetitions all done)."""
        return False

    def _extras(self) -> dict[str, Any]:
        """Fields of this loop's samples beyond the common ones (:class:`LoopSample`)."""
        return {}

    def _run(self, duration_s: float | None, watchdog: bool) -> None:
        self._t0 = self.clock.now()
        k = 0
        end = self._end_s = math.inf if duration_s is None else duration_s
        while not self._stop.is_set():
            deadline = self._t0 + k * self.period_s
            if self._done_periods(k) * self.period_s >= end - 1e-12 or self._finished():
                break
            self.clock.sleep_until(deadline)
            late = self.clock.now() - deadline
            missed = late > self.period_s
            if missed:
                skipped = int(late // self.period_s)
                self._missed += skipped
                k += skipped
            self._late.append(late)
            self.supervisor.deadline(missed)
            self.tick(k, late)
            if watchdog and k == 0:
                self.supervisor.start_watchdog()
            k += 1

    def _publish(
        self,
        t_s: float,
        desired: FloatArray,
        angles: FloatArray,
        pressures: FloatArray,
        cmd: SupervisedCommand | None,
        late_s: float,
        tracking: bool = True,
        progress: float | None = None,
        instruction: Instruction | None = None,
    ) -> LoopSample:
        zeros = np.zeros(N_FINGERS)
        self._sequence += 1
        sample = LoopSample(
            sequence=self._sequence,
            t_s=t_s,
            desired_rad=desired,
            measured_rad=angles,
            error_rad=desired - angles,
            command_a_kpa=zeros if cmd is None else cmd.pressure_a_kpa,
            command_b_kpa=zeros if cmd is None else cmd.pressure_b_kpa,
            pressure_kpa=np.asarray(pressures),
            safety_state=self.supervisor.state,
            late_s=late_s,
            tracking=cmd is not None and tracking,
            clock_s=self.clock.now(),
            progress=progress,
            instruction=instruction,
            **self._extras(),
        )
        self.samples.publish(sample)
        return sample

    # -- timing -----------------------------------------------------------------

    def timing(self) -> LoopTiming:
        """Lateness statistics of the periods run so far."""
        late = np.asarray(self._late) if self._late else np.zeros(1)
        return LoopTiming(
            periods=len(self._late),
            missed=self._missed,
            p50_s=float(np.percentile(late, 50)),
            p99_s=float(np.percentile(late, 99)),
            max_s=float(late.max()),
        )


class ControlLoop(PeriodicLoop):
    """One glove, one controller, one trajectory, one supervisor, at a fixed period."""

    def __init__(
        self,
        driver: GloveDriver,
        controller: Controller,
        trajectory: Trajectory,
        supervisor: SafetySupervisor,
        period_s: float = 0.01,
        clock: Clock | None = None,
        startup: StartupIdentification | None = None,
    ) -> None:
        super().__init__(driver, supervisor, period_s, clock)
        self.controller = controller
        self.startup = startup
        """Identifies the hand before tracking starts (:mod:`hardware.hand_identification`):
        its periods hold the trajectory's clock, as a pause does, and do not count."""
        self.trajectory = trajectory
        bounds = trajectory.bounds()
        supervisor.prescribe(*(bounds or (None, None)))
        self._previous = np.zeros(N_FINGERS)
        self._velocity = np.zeros(N_FINGERS)
        self._have_previous = False
        self._resets_seen = supervisor.reset_count
        # Periods spent paused: the trajectory's clock stands still during them.
        self._held_periods = 0
        self._trajectory_k = 0
        self._block_start = -TRAJECTORY_BLOCK
        self._block: tuple[FloatArray, FloatArray, FloatArray] = (np.zeros(0),) * 3
        self._active = trajectory if isinstance(trajectory, ActiveTrajectory) else None
        self._last_desired = np.zeros(N_FINGERS)
        self._was_paused = False
        self._tracking = False
        """Whether a tracking period has run (an active plan's clock starts at the first)."""

    def _finished(self) -> bool:
        return self._active is not None and self._active.finished

    def _extras(self) -> dict[str, Any]:
        if self._active is None:
            return {}
        return {"assistance": self._active.assistance.copy(), "active": self._active.status()}

    def warm_up(self) -> None:
        zeros = np.zeros(N_FINGERS)
        self._desired(0)
        self.controller.step(zeros, zeros, zeros, zeros, zeros, self.period_s)
        self.controller.reset()
        estimate_velocity(zeros, zeros.copy(), zeros.copy(), self.period_s, VELOCITY_FILTER_S)
        self.supervisor.warm_up()

    def _done_periods(self, k: int) -> int:
        return k - self._held_periods

    def _desired(self, k: int) -> tuple[FloatArray, FloatArray, FloatArray]:
        if self.trajectory.live:
            pos, vel, acc = self.trajectory.evaluate(np.array([k * self.period_s]))
            return pos[0], vel[0], acc[0]
        first = self._block_start
        if not first <= k < first + TRAJECTORY_BLOCK:
            first = self._block_start = k
            t = (first + np.arange(TRAJECTORY_BLOCK, dtype=np.float64)) * self.period_s
            self._block = self.trajectory.evaluate(t)
        i = k - first
        return self._block[0][i], self._block[1][i], self._block[2][i]

    def tick(self, k: int, late_s: float = 0.0) -> LoopSample:
        """Period ``k`` (trajectory time ``k · period``)."""
        t_s = k * self.period_s
        sup = self.supervisor
        if sup.reset_count != self._resets_seen:
            # After a reset the controller starts over: what it learnt led to a fault.
            self._resets_seen = sup.reset_count
            self.controller.reset()
            self._have_previous = False
            if self.startup is not None:
                self.startup.restart()
        if self._pause.is_set():
            self._was_paused = True
            return self._tick_paused(k, t_s, late_s)
        if self.startup is not None and not self.startup.done:
            # To an active session the identification is a pause: its wait starts after.
            self._was_paused = True
            return self._tick_identifying(k, t_s, late_s)
        active = self._active
        if active is not None and not self._tracking:
            active.start()
        elif active is not None and self._was_paused:
            active.resumed()
        self._tracking = True
        self._was_paused = False
        self._trajectory_k = k - self._held_periods
        desired, desired_vel, desired_acc = self._desired(self._trajectory_k)
        self._last_desired = desired
        frame = self._read(t_s, desired, late_s)
        if isinstance(frame, LoopSample):
            return frame
        ceilings = None if active is None else (active.limit_a_kpa, active.limit_b_kpa)
        sup.check_frame(frame, desired, ceilings)
        angles = np.ascontiguousarray(frame.angles_rad, dtype=np.float64)
        finite = np.where(np.isfinite(angles), angles, 0.0)  # a dropout trips the supervisor
        if not self._have_previous:
            self._previous[:] = finite
            self._have_previous = True
        estimate_velocity(finite, self._previous, self._velocity, self.period_s, VELOCITY_FILTER_S)
        if active is not None:
            # The setpoint of the next period follows from this frame (intention, scoring).
            active.observe(angles, frame.pressures_kpa)
            self.driver.instruct(active.cue)
            if active.restart:  # a movement begins: what the controller learnt waiting goes
                active.restart = False
                self.controller.reset()
        pa, pb = self.controller.step(
            angles, self._velocity, desired, desired_vel, desired_acc, self.period_s
        )
        if active is not None:
            # Assist as needed: the glove's chambers under the ceilings of the assistance
            # level; the supervisor checks what is sent, as for every mode.
            pa = np.minimum(pa, active.limit_a_kpa)
            pb = np.minimum(pb, active.limit_b_kpa)
        sent = sup.command(pa, pb, angles, np.asarray(frame.pressures_kpa))
        return self._publish(
            t_s, desired, angles, frame.pressures_kpa, sent, late_s, progress=self._progress()
        )

    def _read(self, t_s: float, desired: FloatArray, late_s: float) -> SensorFrame | LoopSample:
        """This period's frame; if the glove does not answer, the link is lost (the
        supervisor vents and latches) and the period's sample, without readings."""
        try:
            return self.driver.read_frame()
        except HardwareError as exc:
            self.supervisor.link_lost(str(exc))
            return self._publish(
                t_s, desired, np.full(N_FINGERS, np.nan), np.zeros((N_FINGERS, 2)), None, late_s
            )

    def _tick_paused(self, k: int, t_s: float, late_s: float) -> LoopSample:
        sup = self.supervisor
        # The trajectory clock stands still: on resume it goes on from here.
        self._held_periods = k + 1 - self._trajectory_k  # resume repeats the held period
        # An active session's plan does not go on while paused (no movement would be
        # scored against a vented glove): its last setpoint is held.
        desired = self._last_desired if self._active else self._desired(self._trajectory_k)[0]
        frame = self._read(t_s, desired, late_s)
        if isinstance(frame, LoopSample):
            return frame
        sup.check_frame(frame, desired)
        sup.vent()
        self.controller.reset()
        self._have_previous = False
        if self.startup is not None:
            self.startup.restart()
        return self._publish(
            t_s,
            desired,
            np.asarray(frame.angles_rad),
            frame.pressures_kpa,
            None,
            late_s,
            progress=self._progress(),
        )

    def _tick_identifying(self, k: int, t_s: float, late_s: float) -> LoopSample:
        """A period of the start-up identification: its protocol's pressures through the
        supervisor, the trajectory's clock held at its start (no setpoint is tracked, so
        the supervisor watches pressures for oscillation, not the tracking error)."""
        startup = self.startup
        assert startup is not None
        sup = self.supervisor
        self._held_periods = k + 1 - self._trajectory_k
        desired = self._desired(self._trajectory_k)[0]
        frame = self._read(t_s, desired, late_s)
        if isinstance(frame, LoopSample):
            return frame
        sup.check_frame(frame)
        angles = np.ascontiguousarray(frame.angles_rad, dtype=np.float64)
        pa, pb = startup.command()
        sent = sup.command(pa, pb, angles, np.asarray(frame.pressures_kpa))
        identified = startup.record(angles, sent)
        if identified is not None:
            self.controller = identified
            self._have_previous = False
        return self._publish(
            t_s, desired, angles, frame.pressures_kpa, sent, late_s, tracking=False
        )

    def _progress(self) -> float | None:
        if not math.isfinite(self._end_s):
            return None
        return min(self._trajectory_k * self.period_s / self._end_s, 1.0)
