"""Active mode: an EMG onset arriving over LSL → the glove's assistance switched on.

A real LSL outlet in this process plays a simulated patient's EMG (2 kHz, one channel,
pushed in 10 ms chunks, as an amplifier sends them) with a burst every few seconds; a
loop process (simulated glove, 100 Hz, the session's own code path) reads it. For each
burst, the moment the pipeline's onset is due is computed offline on the very samples
sent (:class:`pamcore.emg.EmgIntent`: the band-pass, RMS envelope and ``min_on_s`` are
the stated delays, before that moment); its latency is the loop's clock at the first
period whose assistance is above zero (``LoopSample.clock_s``) minus the time the chunk
holding that sample was pushed (both ``time.perf_counter``, CLOCK_MONOTONIC). That is
the part beyond the stated delays: LSL transport, the loop's period, the setpoint's
one-period lag. With ``--load`` a CPU-bound process runs beside it.

    .venv/bin/python benchmarks/bench_emg_latency.py --bursts 20
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import time

import numpy as np

from hardware.active import ActiveSpec
from hardware.config import SimulatedGloveConfig
from hardware.emg import EmgSourceSpec
from hardware.process import LoopProcess, LoopSpec
from hardware.safety import SafetyEvent, SafetyLimits
from pamcore.assistance import full_assistance_kpa
from pamcore.controllers import ControllerSetup
from pamcore.emg import EmgIntent
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig
from pamcore.tracking import desired_samples
from pamcore.trajectories import PassiveTrajectory
from tests.active_helpers import EmgPlayer

START_S = 4.0
EVERY_S = 6.0


def _busy(stop: object) -> None:
    while not stop.is_set():  # type: ignore[attr-defined]
        sum(i * i for i in range(10_000))


def _onsets(player: EmgPlayer, spec: EmgSourceSpec) -> list[int]:
    """Sample indices at which the pipeline declares each onset (chunks of 20)."""
    intent = EmgIntent(player.rate_hz, 1, spec.settings)
    t = np.arange(len(player.signal)) / player.rate_hz
    out = []
    for k in range(0, len(t), 20):
        for e in intent.update(t[k : k + 20], player.signal[k : k + 20]):
            if e.kind == "onset":
                out.append(round(float(e.t_s) * player.rate_hz))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--bursts", type=int, default=20)
    parser.add_argument("--load", action="store_true", help="a CPU-bound process beside it")
    args = parser.parse_args()
    duration = START_S + EVERY_S * args.bursts + 1.0
    bursts = [(START_S + i * EVERY_S, START_S + i * EVERY_S + 0.5, 0.5) for i in range(args.bursts)]
    player = EmgPlayer(duration, bursts=bursts, seed=1)
    emg = EmgSourceSpec(name=player.name)
    target = np.full(5, 1.0)
    model = pam_model(PlantConfig.paper_twin())
    active = ActiveSpec(
        target,
        args.bursts + 1,
        movement_s=2.0,
        hold_s=0.5,
        start_after_s=600.0,
        intent="emg",
        emg=emg,
        full_kpa=full_assistance_kpa(model, target),
        model=model,
    )
    centres = PassiveTrajectory(peak_rad=target, period_s=5.0)
    setup = ControllerSetup(model, desired_samples(centres, 0.01))
    spec = LoopSpec(
        SimulatedGloveConfig(), "pamdash", setup, centres, SafetyLimits(), 0.01, active=active
    )
    stop = mp.Event()
    load = mp.Process(target=_busy, args=(stop,), daemon=True) if args.load else None
    if load is not None:
        load.start()
    proc = LoopProcess(spec)
    proc.start()
    player.start()
    samples = []
    events = []
    try:
        end = time.perf_counter() + duration
        while time.perf_counter() < end:
            samples += proc.samples()
            events += proc.events()
            time.sleep(0.05)
        samples += proc.samples()
        events += proc.events()
    finally:
        proc.stop()
        player.stop()
        stop.set()
    onsets = _onsets(player, emg)
    pushed = np.array(player.pushed)
    assisted = [(s.clock_s, s.assistance) for s in samples if s.assistance is not None]
    latencies = []
    matched = []
    for k in onsets:
        due = pushed[np.searchsorted(pushed[:, 0], k + 1), 1]  # the chunk holding sample k
        first = next((t for t, a in assisted if t >= due - 0.05 and np.any(a > 0)), None)
        matched.append(first is not None and first - due < 1.0)
        if matched[-1]:
            latencies.append(first - due)
    lat = np.array(latencies) * 1e3
    delay = EmgIntent(player.rate_hz, 1, emg.settings)
    stated = (delay.envelope.delay_s + emg.settings.min_on_s) * 1e3
    print(
        f"{len(lat)} of {len(onsets)} onsets switched the assistance on"
        f"{' (CPU-bound process beside it)' if args.load else ''}; onset due → assistance: "
        f"p50 {np.percentile(lat, 50):.1f} ms, p99 {np.percentile(lat, 99):.1f} ms, "
        f"max {lat.max():.1f} ms; stated delays before that: envelope "
        f"{delay.envelope.delay_s * 1e3:.1f} ms + min_on_s {emg.settings.min_on_s * 1e3:.0f} ms "
        f"= {stated:.0f} ms"
    )
    for e in events:
        if isinstance(e, SafetyEvent) and (e.latched or e.alarm.value.startswith("source_")):
            print(f"{e.alarm.value} at {e.timestamp_s:.2f}: {e.message}")
    for k, ok in zip(onsets, matched, strict=True):
        if not ok:
            due = pushed[np.searchsorted(pushed[:, 0], k + 1), 1]
            near = [s for s in samples if abs(s.clock_s - due) < 0.02 and s.active is not None]
            phase = near[0].active.phase if near and near[0].active else "no sample near it"
            print(f"onset at {k / player.rate_hz:.2f} s unmatched: the loop was {phase}")


if __name__ == "__main__":
    main()
