"""EMG intention from a real LSL outlet (pylsl on loopback) drives active training."""

from __future__ import annotations

import time

import numpy as np
import pytest

from hardware.clock import MonotonicClock
from hardware.emg import EmgSourceSpec, EmgStreamError, LslEmgSource, find_emg_stream
from hardware.loop import LoopSample
from hardware.supervised import active_virtual_rig
from tests.active_helpers import EmgPlayer, active_spec, patient_glove


def _phase_times(samples: list[LoopSample], t0: float) -> list[tuple[str, float]]:
    """Each phase change: (phase, seconds since the player's first sample)."""
    out: list[tuple[str, float]] = []
    for s in samples:
        assert s.active is not None
        if not out or out[-1][0] != s.active.phase:
            out.append((s.active.phase, s.clock_s - t0))
    return out


@pytest.mark.alone  # its timing failed beside another test worker (pytest -n 2)
@pytest.mark.slow  # over 10 s: outside make test-fast
def test_emg_bursts_start_and_release_the_grasp_and_noise_does_not() -> None:
    player = EmgPlayer(
        13.5,
        bursts=[(5.5, 5.9, 0.5), (8.2, 8.5, 0.5), (9.0, 11.2, 0.5)],
        spikes=[(3.7, 0.01, 2e-3)],  # an electrode pop: 10 ms at 200 rests
        artefacts=[(4.2, 4.7, 1e-3)],  # a movement artefact: 3 Hz at 100 rests
    )
    spec = active_spec(
        repetitions=5,
        movement_s=2.0,
        hold_s=30.0,
        start_after_s=60.0,
        intent="emg",
        emg=EmgSourceSpec(name=player.name),
    )
    emg = LslEmgSource(spec.emg)  # type: ignore[arg-type]
    clock = MonotonicClock()
    rig = active_virtual_rig(patient_glove(clock, 0.0), spec, emg)
    sub = rig.loop.samples.subscribe(100_000)
    rig.loop.start()  # warmed up and running before the patient's EMG begins
    player.start()
    try:
        time.sleep(13.5)
    finally:
        rig.loop.stop()
        player.stop()
        emg.close()
    phases = _phase_times(sub.drain(), player.t0)
    names = [p for p, _ in phases]
    assert names == ["baseline", "waiting", "moving", "holding", "releasing", "waiting"], phases
    at = dict(phases[1:5])
    assert 3.0 <= at["waiting"] < 3.5  # the rest baseline: 3 s, then listening
    # The pop and the artefact started nothing; the burst at 5.5 s did, after the
    # envelope's delay and min_on_s (about 0.2 s) and the loop's period.
    assert 5.6 < at["moving"] < 6.0
    # The short burst at 8.2 s did not release the grasp; the contraction held from 9 s
    # did, switch_hold_s after its onset.
    assert 9.0 + 1.5 < at["releasing"] < 9.0 + 1.5 + 0.45
    assert rig.trajectory.repetitions == 1 and rig.supervisor.state == "ok"
    assert rig.trajectory.last is not None and rig.trajectory.last.initiated_by == "patient"


def test_a_stream_that_stops_pauses_the_session_vented_and_named() -> None:
    player = EmgPlayer(8.0, stop_at_s=4.0)
    spec = active_spec(repetitions=2, intent="emg", emg=EmgSourceSpec(name=player.name))
    emg = LslEmgSource(spec.emg)  # type: ignore[arg-type]
    rig = active_virtual_rig(patient_glove(MonotonicClock(), 0.0), spec, emg)
    events = rig.supervisor.events.subscribe(100)
    sub = rig.loop.samples.subscribe(100_000)
    rig.loop.start()  # warmed up and running before the patient's EMG begins
    player.start()
    try:
        time.sleep(7.0)
    finally:
        rig.loop.stop()
        player.stop()
        emg.close()
    notices = [e for e in events.drain() if e.alarm.value == "source_pause"]
    assert len(notices) == 1 and "EMG" in notices[0].message and "stopped" in notices[0].message
    assert rig.loop.paused
    late = [s for s in sub.drain() if s.clock_s - player.t0 > 6.2]
    assert late and not any(s.tracking and np.any(s.command_a_kpa > 0) for s in late)


@pytest.mark.parametrize(
    ("channels", "rate", "field"), [(2, 2000.0, "channels"), (1, 500.0, "rate_hz")]
)
def test_a_stream_of_the_wrong_layout_is_refused_naming_it(
    channels: int, rate: float, field: str
) -> None:
    player = EmgPlayer(0.1, channels=channels, rate_hz=rate)
    with pytest.raises(EmgStreamError) as err:
        find_emg_stream(EmgSourceSpec(name=player.name, channels=1))
    assert err.value.field == field
    assert player.name in str(err.value)


def test_no_such_stream_is_named() -> None:
    with pytest.raises(EmgStreamError, match="no LSL stream") as err:
        find_emg_stream(EmgSourceSpec(name="pamdash-nobody", stream_type=None, timeout_s=0.3))
    assert err.value.field == "name"
