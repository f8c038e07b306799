"""``bench tracking --supervised`` and ``--set``: the bench through the safety supervisor, as a
session runs (docs/bench.md), with a controller's documented settings changed.

The supervisor must catch the paper RBFNNO with its adaptation gain raised 4× within 2 s of
the onset of its ringing, and must never stop pamdash's controller (docs/safety.md)."""

from __future__ import annotations

import json
import re
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import butter, sosfilt

from hardware.oscillation import BLOCK_S, WINDOW_BLOCKS
from hardware.safety import SafetyLimits
from hardware.supervised import run_supervised
from pamcore.controllers import (
    DEFAULT_CONTROLLER,
    SETTINGS,
    ControllerSetup,
    controller_settings,
    make_controller,
)
from pamcore.exceptions import ParameterError
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig
from pamcore.robustness import varied_plant
from pamcore.tracking import TrackingExperiment, desired_samples
from pamcore.trajectories import PassiveTrajectory
from tests.test_cli import pamdash

DOCS = Path(__file__).resolve().parents[1] / "docs"
DT = 0.01


def ringing_onset_s(experiment: TrackingExperiment, threshold_rad: float) -> float | None:
    """When the unsupervised run starts to ring, s: the start of the first window of the
    supervisor's length (1.5 s) over which any finger's tracking error, high-passed at 1 Hz
    by the supervisor's own filter (second-order Butterworth, causal, from rest), has an
    RMS above the oscillation threshold. The window's start, not its end: the earliest the
    ringing can be said to have begun, so "within 2 s of onset" is the strict reading.
    ``None`` if it never does."""
    run = experiment.run()
    dt = experiment.dt_s
    high = sosfilt(
        butter(2, 1.0, "highpass", fs=1.0 / dt, output="sos"),
        run.desired_rad - run.measured_rad,
        axis=0,
    )
    n = round(WINDOW_BLOCKS * BLOCK_S / dt)
    squares = np.cumsum(np.vstack([np.zeros((1, high.shape[1])), high * high]), axis=0)
    rms = np.sqrt((squares[n:] - squares[:-n]) / n)  # row j: the window starting at sample j
    ringing = np.flatnonzero(np.any(rms > threshold_rad, axis=1))
    return float(run.t_s[ringing[0]]) if ringing.size else None


@pytest.mark.slow
def test_the_paper_rbfnno_with_gamma_raised_4x_trips_oscillation_within_2_s_of_onset() -> None:
    """The paper's RBFNNO with γ = 4800 (4× Section 4.3's) on the passive protocol: the JSON's
    alarms name ``oscillation`` within 2 s of the ringing's onset, and the glove is latched.
    At the paper's own γ the same measure finds no ringing in the tracking error."""
    threshold = SafetyLimits().oscillation_error_rad
    twin = PlantConfig.paper_twin()
    nominal = TrackingExperiment("rbfnno", twin, "passive", 30.0, DT)
    assert ringing_onset_s(nominal, threshold) is None
    raised = TrackingExperiment("rbfnno", twin, "passive", 10.0, DT, settings={"gamma": 4800.0})
    onset = ringing_onset_s(raised, threshold)
    assert onset is not None
    out = pamdash(
        "bench",
        "tracking",
        "--controller",
        "rbfnno",
        "--set",
        "gamma=4800",
        "--json",
        "--trajectory",
        "passive",
        "--duration",
        "10",
        "--supervised",
    )
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["settings"] == {"gamma": 4800.0} and data["supervised"] is True
    latched = [a for a in data["alarms"] if a["latched"]]
    assert latched, data["alarms"]
    first = latched[0]
    assert set(first) >= {"t_s", "alarm", "finger", "message"}
    assert first["alarm"] == "oscillation"
    assert first["t_s"] <= onset + 2.0, (onset, first)
    assert first["finger"] in first["message"] and re.search(r"\d+(\.\d+)? Hz", first["message"])
    assert out.stderr == ""  # the alarms are in the JSON, not also logged


def test_pamdash_never_raises_an_alarm_on_the_supervised_passive_protocol() -> None:
    """The default controller through the supervisor, four passive cycles: not one event
    (no latch, and no hold at the range or the prescription either); and it tracks."""
    experiment = TrackingExperiment(DEFAULT_CONTROLLER, PlantConfig.paper_twin(), "passive", 100.0)
    result = run_supervised(experiment)
    assert result.alarms == ()
    stats = result.run.statistics(20.0, 50.0)
    assert all(s.stable.rmse_rad < 0.05 for s in stats.values())


def test_pamdash_never_trips_across_a_robustness_family_through_the_supervisor() -> None:
    """Three hands of the robustness family (docs/results.md), two passive cycles each:
    nothing latches. The family's sensors are up to 3× noisier than the paper twin's
    (0.015-0.024 rad), and a reading that noise puts 0.05 rad below the rest holds
    extension for a period (``overshoot_hold``, medium, docs/safety.md): that is all it
    raises, and the finger itself (the twin's true angle) stays within the margin."""
    rng = np.random.default_rng(12)
    margin = SafetyLimits().overshoot_margin_rad
    for k in range(3):
        plant = varied_plant(PlantConfig.paper_twin(), rng)
        experiment = TrackingExperiment(DEFAULT_CONTROLLER, plant, "passive", 50.0, seed=k)
        result = run_supervised(experiment)
        raised = {e.alarm.value for _, e in result.alarms}
        assert raised <= {"overshoot_hold"}, (k, [e.message for _, e in result.alarms])
        run = result.run
        assert np.all(run.true_angle_rad <= run.desired_rad.max(axis=0) + margin)
        assert np.all(run.true_angle_rad >= run.desired_rad.min(axis=0) - margin)


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (
            ["tracking", "--controller", "rbfnno", "--set", "gama=4800"],
            "gama: no such setting of rbfnno; allowed: kp, kd, gamma, q",
        ),
        (
            ["tracking", "--controller", "default", "--set", "kp=1e9"],
            "kp: must be a finite number in [0, 5000], got 1000000000.0",
        ),
        (["tracking", "--controller", "pid", "--set", "ki=fast"], "ki: must be a number"),
        (["tracking", "--controller", "pid", "--set", "ki=1", "--set", "ki=2"], "ki: given twice"),
        (
            ["robustness", "--controller", "bpnn", "--set", "alpha=1"],
            "alpha: must be a finite number in [0, 1), got 1.0",
        ),
    ],
)
def test_bad_set_is_one_line_and_exit_2(args: list[str], says: str) -> None:
    out = pamdash("bench", *args)
    assert out.returncode == 2
    assert out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and says in lines[0], out.stderr


@pytest.mark.slow
def test_every_controller_takes_each_of_its_settings() -> None:
    """Each documented setting of each controller reaches the controller it builds: a
    changed value gives different parameters, an unknown name or bad value is refused."""
    setup = ControllerSetup(
        pam_model(PlantConfig.paper_twin()), desired_samples(PassiveTrajectory(), DT)
    )
    for name, kind in SETTINGS.items():
        default = make_controller(name, setup).params
        defaults = kind.defaults()
        for setting in kind.names:
            values = asdict(defaults)
            value = values.get(setting, values.get("gains", {}).get(setting))
            assert isinstance(value, float), (name, setting)
            changed = value * 0.5 if value else 0.5
            params = make_controller(name, setup, {setting: changed}).params
            assert not np.array_equal(params, default), (name, setting)
        with pytest.raises(ParameterError, match="no such setting"):
            controller_settings(name, {"no_such_setting": 1.0})
        with pytest.raises(ParameterError, match=kind.names[0]):
            controller_settings(name, {kind.names[0]: float("nan")})


def test_the_settings_table_in_the_docs_names_every_setting() -> None:
    """docs/bench.md lists each controller's settings (pamdash's: docs/control.md)."""
    documented: dict[str, set[str]] = {}
    current: list[str] = []
    for line in (DOCS / "bench.md").read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 4 or not line.startswith("|"):
            continue
        if cells[0]:
            current = re.findall(r"`([\w-]+)`", cells[0])
        for c in current:
            documented.setdefault(c, set()).update(re.findall(r"`(\w+)`", cells[1]))
    control = (DOCS / "control.md").read_text(encoding="utf-8")
    documented["pamdash"] = set(re.findall(r"^\| `(\w+)` \|", control, re.MULTILINE))
    assert {c: documented.get(c, set()) for c in SETTINGS} == {
        c: set(kind.names) for c, kind in SETTINGS.items()
    }
