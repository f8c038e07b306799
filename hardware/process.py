"""The control loop in a process of its own, for when the program around it is busy.

In the same process, any CPU-bound Python thread (a web request, the 3D view,
report rendering) holds the GIL for up to its 5 ms switch interval, and a
1 kHz loop misses most of its deadlines (``docs/performance.md``). So the
server runs the loop in a child process: the child builds the driver,
supervisor, controller and loop from a picklable :class:`LoopSpec`, runs the
loop in its main thread, and forwards samples and safety events to the parent
through bounded queues that drop rather than wait. Commands (emergency stop,
reset, stop) arrive on a pipe, and SIGUSR1 is an emergency stop too, so a
hardware button wired to a signal reaches the loop without the parent.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing as mp
import os
import queue
import signal
import threading
import time
from dataclasses import dataclass
from multiprocessing.connection import Connection
from multiprocessing.context import ForkServerContext
from typing import Any

import numpy as np

from hardware.active import ActiveSpec, ActiveTrajectory
from hardware.clock import Clock
from hardware.config import (
    NiDaqGloveConfig,
    SerialGloveConfig,
    SimulatedGloveConfig,
    in_real_time,
    loop_clock,
    make_driver,
)
from hardware.driver import GloveDriver
from hardware.emg import LslEmgSource
from hardware.errors import HardwareError
from hardware.hand_identification import StartupIdentification
from hardware.loop import ControlLoop, LoopSample, LoopTiming, PeriodicLoop
from hardware.mirror import MirrorSpec, MirrorTrajectory, open_source
from hardware.priority import realtime_priority, settle_heap
from hardware.protocol_run import Protocol, ProtocolRun
from hardware.safety import SafetyEvent, SafetyLimits, SafetySupervisor
from hardware.takes import AngleSource
from pamcore.controllers import Controller, ControllerSetup, make_controller
from pamcore.exceptions import PamcoreError
from pamcore.hand_model import HandModel, startup_schedule, with_hand_model
from pamcore.trajectories import Trajectory

log = logging.getLogger(__name__)

FORWARD_EVERY_S = 0.005
START_TIMEOUT_S = 60.0
SIMULATION_NICENESS = 10
"""How much lower a simulated glove faster than real time is scheduled (``os.nice``)."""
FLUSH_TIMEOUT_S = 2.0
"""At its end, how long the child waits to hand its last samples and events over, s."""


@dataclass(frozen=True)
class LoopSpec:
    """Everything the child needs to build the loop; it must pickle."""

    driver: SimulatedGloveConfig | SerialGloveConfig | NiDaqGloveConfig
    controller: str
    setup: ControllerSetup | None
    trajectory: Trajectory | None
    """Both ``None`` for a protocol session."""
    limits: SafetyLimits
    period_s: float = 0.01
    duration_s: float | None = None
    """Trajectory time to run, paused periods not counted; until stopped if ``None``."""
    mirror: MirrorSpec | None = None
    """A live mirror session: the child opens the source and follows it instead of
    ``trajectory`` (which then only placed the controller's RBF centres)."""
    identify_target_rad: tuple[float, ...] | None = None
    """Identify the hand before tracking (:mod:`hardware.hand_identification`), bending
    each finger at most to this angle, rad (0: that finger is left at rest); the
    identified :class:`~pamcore.hand_model.HandModel` goes to the parent with the events."""
    protocol: Protocol | None = None
    """A measurement session (identification, assessment): the child runs this protocol
    (:class:`~hardware.protocol_run.ProtocolRun`) instead of a controller, and hands its
    result back (:attr:`LoopProcess.result`)."""
    active: ActiveSpec | None = None
    """An active session: the child opens the EMG stream (if any) and follows the
    patient's intention instead of ``trajectory`` (RBF centres only, as for mirror)."""


def _forward(sub: Any, out: Any, stop: threading.Event) -> None:
    """Every ``FORWARD_EVERY_S``, what ``sub`` holds to ``out``; once more when stopped, so
    that the loop's last periods reach the parent too."""
    while True:
        stopped = stop.wait(FORWARD_EVERY_S)
        for item in sub.drain():
            # If the parent is behind it loses samples; the loop loses nothing.
            with contextlib.suppress(queue.Full):
                out.put_nowait(item)
        if stopped:
            return


def _child_main(spec: LoopSpec, conn: Connection, samples: Any, events: Any) -> None:
    realtime = in_real_time(spec.driver)
    if not realtime:
        # A simulated glove faster than real time has no hand that waits on it, and runs as
        # fast as its pace allows: it yields the processor to everything else, a real
        # glove's loop above all, instead of taking a core from it.
        os.nice(SIMULATION_NICENESS)
    _child_body(spec, conn, samples, events, realtime)


def _stop_on_signal(supervisor: SafetySupervisor) -> None:
    """Each SIGUSR1 is an emergency stop, taken by this thread (``sigwait``). A handler
    would run in the loop's thread between any two of its steps, and again inside itself
    for a signal that comes while it runs: a storm of stops (a button's bounce, the stop
    line pressed again and again) overflowed the stack and killed the loop."""
    while True:
        signal.sigwait({signal.SIGUSR1})
        supervisor.emergency_stop("signal SIGUSR1")


def _child_body(
    spec: LoopSpec, conn: Connection, samples: Any, events: Any, realtime: bool
) -> None:
    # Blocked in every thread (all start after this), so that only the stop-signal
    # thread's sigwait takes it; one that comes before the glove is built waits for it.
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGUSR1})
    source: AngleSource | None = None
    emg: LslEmgSource | None = None
    try:
        clock = loop_clock(spec.driver)
        emg_spec = None if spec.active is None or spec.active.intent != "emg" else spec.active.emg
        if (spec.mirror is not None or emg_spec is not None) and not realtime:
            raise HardwareError(
                "a simulated glove faster than real time cannot follow a live stream "
                "(a mirror source, EMG): set its speed to 1"
            )
        if spec.mirror is not None:
            source = open_source(spec.mirror.source)
        if emg_spec is not None:
            emg = LslEmgSource(emg_spec)
        driver = make_driver(spec.driver, clock)
        driver.connect()
    except (HardwareError, PamcoreError) as exc:
        for opened in (source, emg):
            if opened is not None:
                opened.close()
        conn.send(("error", str(exc)))  # the parent raises it: one clear sentence
        return
    supervisor = SafetySupervisor(driver, spec.limits, clock, spec.period_s)
    loop = _build_loop(spec, driver, supervisor, clock, source, emg, events)
    signal.signal(signal.SIGTERM, lambda *_: loop.request_stop())
    # Built and warmed up at normal priority: compiling (seconds on a cold cache) at
    # real-time priority could take a core from another station's running loop.
    loop.warm_up()
    settle_heap()
    # From here every thread of this process real-time, not only the loop's: the loop needs
    # the GIL, and a helper thread (forwarder, pipe listener, watchdog, the queues' feeders)
    # that held it while preempted by the busy server would stall the loop (priority
    # inversion: 80-100 ms stalls under API load with only the loop's thread real-time).
    # A SIGUSR1 that came meanwhile waits for the stop-signal thread (blocked until then).
    with realtime_priority() if realtime else contextlib.nullcontext(False):
        threading.Thread(
            target=_stop_on_signal, args=(supervisor,), name="stop-signal", daemon=True
        ).start()
        stop = threading.Event()
        forwarders = [
            threading.Thread(
                target=_forward, args=(loop.samples.subscribe(4096), samples, stop), daemon=True
            ),
            threading.Thread(
                target=_forward, args=(supervisor.events.subscribe(4096), events, stop), daemon=True
            ),
        ]

        def listen() -> None:
            while True:
                try:
                    kind, arg = conn.recv()
                except (EOFError, OSError):
                    supervisor.emergency_stop("the parent process went away")
                    loop.request_stop()
                    return
                if kind == "estop":
                    supervisor.emergency_stop(arg)
                elif kind == "reset":
                    supervisor.reset(arg)
                elif kind == "pause":
                    loop.pause()
                elif kind == "resume":
                    loop.resume()
                elif kind == "timing":
                    conn.send(("timing", loop.timing()))
                elif kind == "stop":
                    loop.request_stop()
                    return

        for t in forwarders:
            t.start()
        threading.Thread(target=listen, daemon=True).start()
        conn.send(("ready", None))
        try:
            loop.run(spec.duration_s, watchdog=True)
        finally:
            supervisor.stop_watchdog()
            supervisor.vent()
            driver.disconnect()
            for opened in (source, emg):
                if opened is not None:
                    opened.close()
            log.warning("control loop stopped: glove vented and disconnected")
            stop.set()
            for t in forwarders:
                t.join()
            # Everything into the pipes before "stopped": the parent's last drain, on that
            # message, then finds the last samples.
            _flush_or_drop((samples, events), FLUSH_TIMEOUT_S)
            with contextlib.suppress(OSError):  # the parent may be gone
                if isinstance(loop, ProtocolRun):
                    conn.send(("result", loop.protocol.result()))
                conn.send(("stopped", loop.timing()))


def _startup(spec: LoopSpec, setup: ControllerSetup, events: Any) -> StartupIdentification | None:
    """The start-up identification ``spec`` asks for; its result joins the events queue."""
    if spec.identify_target_rad is None:
        return None
    model = setup.model
    schedule = startup_schedule(
        model,
        np.asarray(spec.identify_target_rad),
        spec.period_s,
        setup.limits.bias_kpa,
        setup.hysteresis_n_m,
    )

    def build(hand: HandModel) -> Controller:
        return make_controller(spec.controller, with_hand_model(setup, hand))

    def tell(hand: HandModel) -> None:
        with contextlib.suppress(queue.Full):
            events.put_nowait(hand)

    return StartupIdentification(schedule, model, build, tell)


def _build_loop(
    spec: LoopSpec,
    driver: GloveDriver,
    supervisor: SafetySupervisor,
    clock: Clock,
    source: AngleSource | None,
    emg: LslEmgSource | None,
    events: Any,
) -> PeriodicLoop:
    """The protocol's run, or the control loop of the spec's controller and trajectory,
    all on the glove's ``clock``."""
    if spec.protocol is not None:
        return ProtocolRun(driver, spec.protocol, supervisor, spec.period_s, clock)
    if spec.setup is None or spec.trajectory is None:
        raise ValueError("a session without a protocol needs a controller setup and trajectory")
    trajectory: Trajectory = spec.trajectory
    loops: list[ControlLoop] = []

    def pause_loop() -> None:  # the loop is built below, with this trajectory
        loops[0].pause()

    if spec.mirror is not None and source is not None:
        m = spec.mirror
        trajectory = MirrorTrajectory(
            source,
            m.mapping,
            clock,
            m.cutoff_hz,
            m.policy,
            m.max_rate_rad_s,
            notify=supervisor.notify,
            pause=pause_loop,
        )
    if spec.active is not None:
        trajectory = ActiveTrajectory(
            spec.active, clock, emg, notify=supervisor.notify, pause=pause_loop
        )
    loop = ControlLoop(
        driver,
        make_controller(spec.controller, spec.setup),
        trajectory,
        supervisor,
        spec.period_s,
        clock,
        startup=_startup(spec, spec.setup, events),
    )
    loops.append(loop)
    return loop


def _flush_or_drop(queues: tuple[Any, ...], timeout_s: float) -> None:
    """Hand what the queues still hold to the parent, for at most ``timeout_s`` in all.

    A parent that is gone or hung must not keep this process from ending: at exit,
    multiprocessing would otherwise wait for the queues' threads, blocked on pipes
    nobody reads, forever. What is not handed over by then is dropped.
    """
    deadline = time.monotonic() + timeout_s
    for q in queues:
        q.close()
        flusher = threading.Thread(target=q.join_thread, name="queue-flush", daemon=True)
        flusher.start()
        flusher.join(max(0.0, deadline - time.monotonic()))
        if flusher.is_alive():
            q.cancel_join_thread()


def _context() -> ForkServerContext:
    """Children forked from a server process that has imported this module once.

    Not ``fork``: the parent runs threads (uvicorn, viser, the recorder), and a fork
    copies their locks held. Not ``spawn``: a fresh interpreter imports numpy, numba and
    the stack again for every session (seconds). The fork server starts clean (it is
    spawned), imports this module once, and forks each loop process from there.
    """
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload([__name__])
    return ctx


class LoopProcess:
    """A :class:`~hardware.loop.ControlLoop` running in a child process."""

    def __init__(self, spec: LoopSpec, queue_size: int = 8192) -> None:
        ctx = _context()
        self._conn, child = ctx.Pipe()
        self._samples: Any = ctx.Queue(queue_size)
        self._events: Any = ctx.Queue(queue_size)
        self._proc = ctx.Process(
            target=_child_main,
            args=(spec, child, self._samples, self._events),
            name="control-loop",
            daemon=True,
        )
        self._lock = threading.Lock()
        self._ended = False
        self.final_timing: LoopTiming | None = None
        """The loop's timing once it has stopped (by :meth:`stop` or at the trajectory's end)."""
        self.result: Any = None
        """A protocol's result, once its loop has stopped (``None`` before, or without one)."""

    def start(self) -> None:
        """Start the child; returns once its loop is about to run.

        Raises:
            HardwareError: the glove could not be connected (the message says why).
        """
        self._proc.start()
        if not self._conn.poll(START_TIMEOUT_S):
            self._proc.kill()
            raise HardwareError("the control-loop process did not start")
        kind, message = self._conn.recv()
        if kind == "error":
            self._proc.join()
            raise HardwareError(message)

    def _send(self, kind: str, arg: object = None) -> None:
        with self._lock:
            try:
                self._conn.send((kind, arg))
            except OSError:
                # The child is gone; it vented and disconnected the glove on its way out.
                log.warning("control-loop process gone; %r not delivered", kind)

    def _receive(self, timeout_s: float) -> tuple[str, Any] | None:
        """The child's next message (lock held), noting the loop's end when it comes."""
        try:
            if not self._conn.poll(timeout_s):
                return None
            kind, arg = self._conn.recv()
        except (EOFError, OSError):
            self._ended = True
            return None
        if kind == "result":
            self.result = arg
        elif kind == "stopped":
            self.final_timing = arg
            self._ended = True
        return kind, arg

    @property
    def ended(self) -> bool:
        """Whether the loop has stopped: finished its trajectory, been stopped, or died."""
        with self._lock:
            if not self._ended:
                self._receive(0.0)
            return self._ended or not self._proc.is_alive()

    def pause(self) -> None:
        """Vent and hold the trajectory (not a fault) until :meth:`resume`."""
        self._send("pause")

    def resume(self) -> None:
        self._send("resume")

    def emergency_stop(self, source: str) -> None:
        """Vent now (in the child, from its pipe listener)."""
        self._send("estop", source)

    def reset(self, by: str) -> None:
        self._send("reset", by)

    def timing(self) -> LoopTiming | None:
        """The loop's timing so far; after it has stopped, its final timing."""
        with self._lock:
            if not self._ended:
                try:
                    self._conn.send(("timing", None))
                except OSError:
                    self._ended = True
            while not self._ended:
                message = self._receive(5.0)
                if message is None:
                    break
                if message[0] == "timing":
                    result: LoopTiming = message[1]
                    return result
            return self.final_timing

    def drain(self, source: Any) -> list[Any]:
        out = []
        while True:
            try:
                out.append(source.get_nowait())
            except queue.Empty:
                return out

    def samples(self) -> list[LoopSample]:
        """Samples received since the last call (oldest first; some may have been dropped)."""
        return self.drain(self._samples)

    def events(self) -> list[SafetyEvent | HandModel]:
        """Safety events, and the hand identified at the start (once, if asked for)."""
        return self.drain(self._events)

    def stop(self, timeout_s: float = 10.0) -> None:
        """Stop the loop; the child vents and disconnects the glove before it exits."""
        if not self._proc.is_alive():
            return
        self._send("stop")
        with self._lock:
            while not self._ended and self._receive(timeout_s) is not None:
                pass
        self._proc.join(timeout_s)
        if self._proc.is_alive():
            self._proc.kill()

    @property
    def pid(self) -> int | None:
        return self._proc.pid
