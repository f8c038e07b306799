"""Nothing of its own holds a running loop up: no kernel compiles once it runs, and a
garbage collection walks only what was made since its start.

numba compiles a kernel on its first call, or loads it from its cache (``__pycache__``):
seconds on a new install's cold cache, ~15 ms on a warm one, in whichever period first
calls it. The oscillation detector's, first called after the warm-up, took 1.3 s of the
first period of a fresh clone's first session, and its garbage brought a 125 ms full
collection into the running session, past the watchdog's 50 ms.
Each case runs in a new fork of the loop processes' fork server, where nothing is compiled
yet."""

from __future__ import annotations

import gc
import queue
import sys
import threading
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from time import perf_counter

import numpy as np
import pytest
from numba.core.dispatcher import Dispatcher

from hardware.active import ActiveSpec
from hardware.config import SimulatedGloveConfig, loop_clock, make_driver
from hardware.priority import settle_heap
from hardware.process import LoopSpec, _build_loop, _context
from hardware.safety import Alarm, SafetyLimits, SafetySupervisor
from pamcore.controllers import CONTROLLERS, ControllerSetup
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig
from pamcore.tracking import desired_samples
from pamcore.trajectories import PassiveTrajectory

pytestmark = pytest.mark.realtime

PERIOD_S = 0.01
Commands = tuple[tuple[float, str], ...]


def _compiled() -> dict[str, int]:
    """Each numba kernel of pamdash's packages and how many signatures it has compiled."""
    return {
        f"{name}.{attr}": len(obj.signatures)
        for name, module in list(sys.modules.items())
        if name.split(".")[0] in ("pamcore", "hardware")
        for attr, obj in vars(module).items()
        if isinstance(obj, Dispatcher)
    }


def _compiled_while_running(spec: LoopSpec, seconds: float, commands: Commands) -> list[str]:
    """As the loop process does: build, warm up; then run ``seconds`` of real time, with
    each of ``commands`` (pause, resume, stop, reset) at its time, s. Names each kernel
    that compiled (or loaded from the cache) meanwhile, and each time the loop was late
    enough for the supervisor to say so.

    Other alarms (an oscillation's trip, the case's own emergency stop) are the
    supervisor's doing, tested where it is: they do not fail a case here."""
    clock = loop_clock(spec.driver)
    driver = make_driver(spec.driver, clock)
    driver.connect()
    supervisor = SafetySupervisor(driver, spec.limits, clock, spec.period_s)
    loop = _build_loop(spec, driver, supervisor, clock, None, None, queue.Queue())
    actions: dict[str, Callable[[], None]] = {
        "pause": loop.pause,
        "resume": loop.resume,
        "stop": lambda: supervisor.emergency_stop("test"),
        "reset": lambda: supervisor.reset("test"),
    }
    timers = [threading.Timer(at, actions[name]) for at, name in commands]
    loop.warm_up()
    before = _compiled()
    for timer in timers:
        timer.start()
    try:
        loop.run(seconds)
    finally:
        driver.disconnect()
    late = sorted(k for k, n in _compiled().items() if n > before.get(k, 0))
    for event in supervisor.history:
        if event.alarm in (Alarm.LOOP_STALLED, Alarm.DEADLINE_MISSED):
            late.append(f"{event.alarm.value}: {event.message}")
    return late


def _passive(controller: str) -> LoopSpec:
    traj = PassiveTrajectory(period_s=10.0)
    setup = ControllerSetup(pam_model(PlantConfig.paper_twin()), desired_samples(traj, PERIOD_S))
    return LoopSpec(SimulatedGloveConfig(), controller, setup, traj, SafetyLimits(), PERIOD_S)


def _active() -> LoopSpec:
    """A repetition through every phase (waiting, moving, holding, releasing) in 2.5 s."""
    model = pam_model(PlantConfig.paper_twin())
    active = ActiveSpec.on_model(
        model, np.full(5, 0.5), 1, movement_s=0.5, hold_s=0.3, start_after_s=1.0
    )
    base = _passive("default")
    return replace(base, active=active)


def test_no_kernel_compiles_once_a_loop_runs() -> None:
    # The hand identified first (13 s), then a controller built for it takes over; first,
    # so that the other cases run beside it.
    identified = replace(_passive("default"), identify_target_rad=(0.6,) * 5)
    cases: dict[str, tuple[LoopSpec, float, Commands]] = {
        "identification first": (identified, 14.5, ()),
        "active": (_active(), 3.0, ()),
    }
    cases |= {f"passive, {name}": (_passive(name), 1.5, ()) for name in CONTROLLERS}
    # What the dashboard's buttons do, in the order a session meets them.
    buttons = ((0.4, "pause"), (0.7, "resume"), (1.0, "stop"), (1.2, "pause"), (1.4, "reset"))
    cases["paused, stopped, reset"] = (_passive("default"), 2.5, (*buttons, (1.6, "resume")))
    # Each case in a new fork of the loop processes' own fork server, which has imported
    # the stack and never run a kernel: in this interpreter, earlier tests compiled them all.
    with ProcessPoolExecutor(2, _context(), max_tasks_per_child=1) as pool:
        runs = {case: pool.submit(_compiled_while_running, *a) for case, a in cases.items()}
        late = {case: run.result(timeout=120) for case, run in runs.items()}
    assert late == {case: [] for case in cases}


def _full_collection_s() -> float:
    start = perf_counter()
    gc.collect()
    return perf_counter() - start


def test_a_settled_heap_is_collected_in_a_few_milliseconds() -> None:
    """The loop process, the stop line and the server settle their heaps once started
    (``settle_heap``): a full collection of this process, which holds all of their
    imports and more, then takes a few milliseconds instead of tens to hundreds."""
    untouched = _full_collection_s()
    settle_heap()
    try:
        settled = _full_collection_s()
    finally:
        gc.unfreeze()
    assert settled < 0.005 and settled < untouched / 5, (settled, untouched)
