"""A second (simulated) glove on the healthy hand as the source of mirror mode's angles.

With no commands a simulated finger stays at rest, so the test plays the person:
it moves the healthy glove's fingers by sending it pressures through a safety
supervisor of its own. The source only reads.
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from hardware.clock import VirtualClock
from hardware.config import FaultSpec, SimulatedGloveConfig
from hardware.driver import SupervisedCommand
from hardware.drivers.simulated import SimulatedGlove
from hardware.safety import SafetySupervisor
from hardware.takes import AngleSource, GloveAngleSource, SourceError, TakeRecorder
from pamcore.mirror import MirrorMapping, OneEuroFilter, contralateral
from pamcore.parameters import table2_arrays

PERIOD_S = 0.01


class CountingGlove(SimulatedGlove):
    """The simulated glove, counting the commands that reach it."""

    def __init__(self, config: SimulatedGloveConfig, clock: VirtualClock) -> None:
        super().__init__(config, clock)
        self.sends = 0

    def send(self, command: SupervisedCommand) -> None:
        self.sends += 1
        super().send(command)


def make(faults: list[FaultSpec] | None = None) -> tuple[VirtualClock, CountingGlove]:
    clock = VirtualClock()
    return clock, CountingGlove(SimulatedGloveConfig(seed=5, faults=faults or []), clock)


def move_hand(
    clock: VirtualClock,
    person: SafetySupervisor,
    source: GloveAngleSource,
    seconds: float,
    pressure_kpa: float,
    recorder: TakeRecorder | None = None,
) -> list[tuple[float, np.ndarray]]:
    """The person presses with ``pressure_kpa`` for ``seconds``; what the source reads."""
    got: list[tuple[float, np.ndarray]] = []
    angles = np.zeros(5)
    for _ in range(round(seconds / PERIOD_S)):
        person.command(np.full(5, pressure_kpa), np.zeros(5), angles)
        clock.advance(PERIOD_S)
        samples = source.pull() if recorder is None else recorder.pull_from(source)
        got += samples
        if samples:
            angles = np.nan_to_num(samples[-1][1])
    return got


def test_the_healthy_glove_is_read_and_never_commanded() -> None:
    clock, healthy = make()
    source = GloveAngleSource(healthy)  # connects it
    assert isinstance(source, AngleSource) and healthy.is_connected
    person = SafetySupervisor(healthy, clock=clock)
    rest = move_hand(clock, person, source, 0.5, 0.0)
    assert np.all(np.abs(np.vstack([a for _, a in rest])) < 0.05)
    sends_by_person = healthy.sends
    grasp = move_hand(clock, person, source, 2.0, 120.0)
    assert healthy.sends - sends_by_person == 200  # every command came from the person
    before = healthy.sends
    for _ in range(50):
        clock.advance(PERIOD_S)
        source.pull()
    assert healthy.sends == before  # the source alone sends nothing
    closed = grasp[-1][1]
    assert np.all(closed > 0.3), closed  # thumb and little (100 mm PAMs) bend least
    t = np.array([s[0] for s in rest + grasp])
    np.testing.assert_allclose(np.diff(t), PERIOD_S)  # one new frame per period
    source.close()
    assert not healthy.is_connected
    with pytest.raises(SourceError, match="is closed"):
        source.pull()
    source.close()


def test_the_source_modules_cannot_command_a_valve() -> None:
    modules = sorted((Path(__file__).parents[1] / "hardware" / "takes").glob("*.py"))
    assert len(modules) > 1
    for module in modules:
        tree = ast.parse(module.read_text())
        imported = {
            alias.name
            for node in ast.walk(tree)
            if isinstance(node, ast.ImportFrom | ast.Import)
            for alias in node.names
        } | {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
        assert "hardware.safety" not in imported, module.name
        assert "SupervisedCommand" not in imported, module.name
        assert not any(
            isinstance(n, ast.Attribute) and n.attr in ("send", "command") for n in ast.walk(tree)
        ), module.name


def test_healthy_glove_to_affected_desired_angles() -> None:
    """Healthy glove → 1€ filter → mapping: the desired angles stay in the affected range."""
    clock, healthy = make()
    source = GloveAngleSource(healthy)
    person = SafetySupervisor(healthy, clock=clock)
    flex, ext = table2_arrays()
    affected = MirrorMapping(
        flex, ext, affected_flexion_rad=flex * 0.4, affected_extension_rad=ext * 0.5
    )
    smooth = OneEuroFilter(min_cutoff_hz=1.5, beta=0.5)
    recorder = TakeRecorder(source="healthy glove")
    desired = []
    for pressure in (0.0, 150.0, 0.0):
        for t, a in move_hand(clock, person, source, 1.5, pressure, recorder):
            desired.append(affected.map(contralateral(smooth.step(a, PERIOD_S), "left")))
            assert t > 0.0
    d = np.vstack(desired)
    assert np.all(d <= flex * 0.4 + 1e-12) and np.all(d >= -ext * 0.5 - 1e-12)
    assert np.all(d.max(axis=0) > 0.2)  # the affected hand is asked to close ...
    # ... and to open again, as far as the healthy glove did (the twin's hysteresis holds
    # the thumb and little finger back).
    assert np.all(d[-1] < 0.8 * d.max(axis=0))
    assert np.all(d[-1, 1:4] < 0.5 * d.max(axis=0)[1:4])
    take = recorder.take()
    assert take.n_frames == 450 and take.rate_hz == pytest.approx(100.0)
    assert take.bad == [] and take.source == "healthy glove"
    source.close()


def test_sensor_dropout_and_a_lost_link_on_the_healthy_glove() -> None:
    faults = [
        FaultSpec(kind="sensor_dropout", start_s=0.3, duration_s=0.5, finger=1),
        FaultSpec(kind="disconnect", start_s=1.5),
    ]
    clock, healthy = make(faults)
    source = GloveAngleSource(healthy)
    recorder = TakeRecorder(source="healthy glove")
    for _ in range(140):
        clock.advance(PERIOD_S)
        recorder.pull_from(source)
    take = recorder.take()
    index = take.angles_rad[:, 1]
    # The first sample is at 0.01 s on the glove's clock, so frame k is at (k + 1) · 10 ms.
    assert np.all(np.isnan(index[29:79])) and np.all(np.isfinite(np.delete(index, range(29, 79))))
    assert take.bad == ["index: frames 29-78 read NaN (0.290-0.780 s, 0.500 s), left as gap"]
    clock.advance(0.2)
    with pytest.raises(SourceError, match=r"healthy-hand simulated glove: .*link lost"):
        source.pull()
    source.close()
