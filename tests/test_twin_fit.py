"""Fitting the twin to recordings: the protocol, parameter recovery on twins the fit is not
told about, prediction of a held-out passive session, bad recordings, and the CLI.

The hidden plant has every finger perturbed differently from the paper twin (seeded:
stiffness, hysteresis, damping, valve and tube time constants, dead band): five hidden twins,
since the fingers share nothing. It is recorded by ``pamdash bench identify`` through the
safety supervisor and fitted by ``pamdash twin fit``, which starts from the paper twin and
is told nothing else. (One fit of five fingers keeps the module near 30 s of CPU.)
"""

from __future__ import annotations

import contextlib
import io
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from backend.cli import main
from backend.reports.exports import SAMPLE_COLUMNS, sample_csv_header, sample_csv_text
from backend.storage.codec import SampleBlock
from pamcore.controllers import make_controller
from pamcore.controllers.setup import ControllerSetup
from pamcore.identification import (
    IDENTIFICATION_MAX_B_KPA,
    MAX_PROTOCOL_S,
    MECHANICS_FIELDS,
    RECORDING_COLUMNS,
    Recording,
    RecordingError,
    _sensor_mean,
    check_recording,
    identification_commands,
    plant_toml,
    read_recording,
)
from pamcore.parameters import CHAMBER_A_MAX_KPA, FINGERS, N_FINGERS
from pamcore.plant import DigitalTwin, pack_parameters, replay_commands
from pamcore.plant_config import PlantConfig
from pamcore.simulation import simulate
from pamcore.tracking import trajectory_named

PERTURBED = {
    # field: (low, high) factor on the paper twin's value, drawn per finger
    "finger_flexion_stiffness_n_m_rad": (0.5, 2.0),
    "finger_extension_stiffness_n_m_rad": (0.7, 1.4),
    "finger_damping_n_m_s_rad": (0.75, 1.3),
    "hysteresis_torque_n_m": (0.6, 1.5),
    "hysteresis_width_rad": (0.7, 1.4),
    "valve_time_constant_s": (0.7, 1.5),
    "fill_time_constant_s": (0.7, 1.4),
    "vent_time_constant_s": (0.7, 1.4),
    "valve_deadband_kpa": (0.5, 2.0),
}

RELATIVE_TOLERANCE = {
    "finger_extension_stiffness_n_m_rad": 0.05,
    "finger_damping_n_m_s_rad": 0.05,
    "hysteresis_torque_n_m": 0.10,
    "hysteresis_width_rad": 0.15,
    "valve_time_constant_s": 0.30,
    "fill_time_constant_s": 0.15,  # rises are 100 kPa/s ramps: the fill is seen less sharply
    "vent_time_constant_s": 0.10,
    "valve_deadband_kpa": 0.20,
    "sensor_noise_rad": 0.10,
    "pressure_ripple_kpa": 0.10,
    "pressure_ripple_time_constant_s": 0.15,
}
"""Recovery within these fractions of the hidden value. The finger's flexion stiffness is
small beside the PAM's own (1-15 %), so it is checked against the total instead:
:data:`FLEXION_STIFFNESS_TOLERANCE`."""
FLEXION_STIFFNESS_TOLERANCE = 0.01
"""|fitted − hidden| K_flex within this fraction of the total flexion stiffness (PAM + finger)."""
PASSIVE_PREDICTION_RMS_RAD = 0.03
"""The fitted twin replays a held-out passive session's commands to within this RMS."""


def _hidden_plant(seed: int) -> PlantConfig:
    paper = PlantConfig.paper_twin()
    rng = np.random.default_rng(seed)
    fingers = []
    for f in paper.fingers:
        update = {
            name: float(getattr(f, name)) * float(rng.uniform(lo, hi))
            for name, (lo, hi) in PERTURBED.items()
        }
        fingers.append(f.model_copy(update=update))
    return PlantConfig(paper.rig, tuple(fingers), f"hidden-{seed}")


def _write_csv(path: Path, t_s: np.ndarray, channels: dict[str, np.ndarray]) -> Path:
    """As the server exports a session: ``backend.reports.exports``."""
    path.write_text(sample_csv_header() + sample_csv_text(SampleBlock(t_s, channels)))
    return path


def _run(argv: list[str]) -> tuple[int, str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main(argv)
    return rc, out.getvalue()


# One worker runs this file (make test's `--dist loadgroup`): its module fixtures record
# and fit the hidden twin once, not once per worker.
pytestmark = pytest.mark.xdist_group("twin_fit")


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("twinfit")


HIDDEN_SEED = 12


@pytest.fixture(scope="module")
def identify_csv(workdir: Path) -> Path:
    """``pamdash bench identify`` on the hidden plant's file."""
    hidden = workdir / "hidden.toml"
    hidden.write_text(plant_toml(_hidden_plant(HIDDEN_SEED)))
    samples = workdir / "identify.csv"
    rc, _ = _run(
        [
            "bench",
            "identify",
            "--plant",
            str(hidden),
            "--seed",
            str(HIDDEN_SEED),
            "--samples",
            str(samples),
        ]
    )
    assert rc == 0
    return samples


@pytest.fixture(scope="module")
def cli_fit(identify_csv: Path, workdir: Path) -> tuple[PlantConfig, dict[str, Any]]:
    """``pamdash twin fit`` on that recording."""
    out = workdir / "fitted.toml"
    rc, stdout = _run(["twin", "fit", str(identify_csv), "--out", str(out), "--json"])
    assert rc == 0
    return PlantConfig.load(out), json.loads(stdout)


def test_recording_columns_are_the_servers_sample_export() -> None:
    assert RECORDING_COLUMNS == SAMPLE_COLUMNS


def test_protocol_stays_within_the_caps_and_five_minutes() -> None:
    s = identification_commands(max_a_kpa=np.array([100.0, 150.0, 150.0, 150.0, 120.0]))
    assert s.duration_s <= MAX_PROTOCOL_S
    assert s.command_a_kpa.shape == s.command_b_kpa.shape == (s.t_s.shape[0], N_FINGERS)
    np.testing.assert_allclose(s.command_a_kpa.max(axis=0), [100.0, 150.0, 150.0, 150.0, 120.0])
    assert s.command_b_kpa.max() == pytest.approx(IDENTIFICATION_MAX_B_KPA)
    # Rises are ramps (at most 100 kPa/s a period), falls are steps.
    assert np.diff(s.command_a_kpa, axis=0).max() <= 100.0 * 0.01 + 1e-9
    assert np.diff(s.command_a_kpa, axis=0).min() < -50.0
    # Open loop on one chamber at a time: never both chambers pressurised together.
    assert not np.any((s.command_a_kpa > 0) & (s.command_b_kpa > 0))
    # The validation part (held back by the fit) is the last quarter, give or take.
    assert 0.2 < 1.0 - s.fit_until_s / s.duration_s < 0.3
    with pytest.raises(ValueError, match="max_a_kpa"):
        identification_commands(max_a_kpa=CHAMBER_A_MAX_KPA + 1.0)


def _check_recovery(
    fitted: PlantConfig, hidden: PlantConfig, undetermined: dict[str, list[str]]
) -> None:
    paper = pack_parameters(hidden)
    for i, name in enumerate(FINGERS):
        f, h = fitted.fingers[i], hidden.fingers[i]
        # The protocol's rises (ramps of 100 kPa/s) never reach the
        # fill-rate limit: reported as not determined, and kept from the base.
        assert "max_fill_rate_kpa_s" in undetermined[name]
        for field in (
            *MECHANICS_FIELDS,
            "valve_time_constant_s",
            "fill_time_constant_s",
            "vent_time_constant_s",
            "valve_deadband_kpa",
        ):
            assert field not in undetermined[name], (name, field)
        for field, tol in RELATIVE_TOLERANCE.items():
            got, want = getattr(f, field), getattr(h, field)
            assert abs(got - want) <= tol * want, (name, field, got, want)
        total = paper[i, 1] + h.finger_flexion_stiffness_n_m_rad  # K_LIN + K_flex
        err = abs(f.finger_flexion_stiffness_n_m_rad - h.finger_flexion_stiffness_n_m_rad)
        assert err <= FLEXION_STIFFNESS_TOLERANCE * total, (name, err, total)


@pytest.mark.slow
def test_fit_recovers_the_hidden_twins(cli_fit: tuple[PlantConfig, dict[str, Any]]) -> None:
    fitted, report = cli_fit
    undetermined = {n: report["fingers"][n]["undetermined"] for n in FINGERS}
    _check_recovery(fitted, _hidden_plant(HIDDEN_SEED), undetermined)
    for name in FINGERS:
        r = report["fingers"][name]
        assert r["holdout_angle_rms_rad"] < 0.02
        assert r["holdout_pressure_rms_kpa"] < 2.5
        # Scaling every torque together is invisible: pressure_gain is not told apart.
        assert r["kept_from_base"]["pressure_gain"]["unique_fraction"] < 0.05


def test_the_fit_expects_what_the_twins_sensor_reads_of_a_vented_chamber() -> None:
    """The sensor clips the ripple at 0: a vented chamber of the paper twin reads
    σ_r/√(2π) on average, as the fit's pressure residual expects, not 0."""
    paper = PlantConfig.paper_twin()
    twin = DigitalTwin(paper, 3)
    vented = np.zeros(N_FINGERS)
    readings = []
    for _ in range(6000):  # 60 s at 10 ms: 1,200 ripple time constants
        twin.step(vented, vented, 0.01)
        readings.append(twin.measure()[1])
    sigma = paper.fingers[0].pressure_ripple_kpa
    (expected,) = _sensor_mean([np.zeros(1)], sigma)
    assert expected[0] == pytest.approx(sigma / np.sqrt(2.0 * np.pi))
    assert float(np.mean(readings)) == pytest.approx(expected[0], rel=0.05)


def test_fitted_twin_predicts_a_held_out_passive_session(
    cli_fit: tuple[PlantConfig, dict[str, Any]], passive_setup: ControllerSetup
) -> None:
    """The paper's RBFNNO runs a passive session on the hidden plant; the fitted twin, fed
    the session's commands, predicts the angles closely, and far better than the paper twin."""
    hidden = _hidden_plant(HIDDEN_SEED)
    run = simulate(
        make_controller("rbfnno", passive_setup),
        hidden,
        trajectory_named("passive"),
        60.0,
        0.01,
        seed=5,
    )
    cmd_a = np.ascontiguousarray(run.pressure_cmd_kpa[:, :, 0])
    cmd_b = np.ascontiguousarray(run.pressure_cmd_kpa[:, :, 1])

    def rms(plant: PlantConfig) -> np.ndarray:
        theta = np.empty_like(cmd_a)
        press = np.empty((*cmd_a.shape, 2))
        replay_commands(pack_parameters(plant), run.t_s, cmd_a, cmd_b, 4, theta, press)
        err: np.ndarray = np.sqrt(np.mean((theta - run.measured_rad) ** 2, axis=0))
        return err

    fitted, paper = rms(cli_fit[0]), rms(PlantConfig.paper_twin())
    assert np.all(fitted < PASSIVE_PREDICTION_RMS_RAD), fitted
    assert np.all(fitted < paper), (fitted, paper)


@pytest.mark.slow
def test_fitted_toml_says_what_was_fitted(
    cli_fit: tuple[PlantConfig, dict[str, Any]], workdir: Path
) -> None:
    text = (workdir / "fitted.toml").read_text()
    assert "fitted to command -> measured chamber pressure" in text
    assert "fitted to measured chamber pressure -> measured angle" in text
    assert "max_fill_rate_kpa_s = 1500.0  # not determined by the recordings" in text


def test_bench_sweep_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "sweep", "--json", "--finger", "index"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["fingers"]) == {"index"}
    r = out["fingers"]["index"]
    assert set(r) == {"flexion_at_max_rad", "extension_at_max_rad", "hysteresis_gap_rad"}
    assert abs(np.degrees(r["flexion_at_max_rad"]) - 118.0) <= 5.0  # Table 2


# -- bad recordings -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def good(identify_csv: Path) -> Recording:
    return read_recording(identify_csv)


Edit = Callable[[dict[str, np.ndarray]], None]


def _variant(
    good: Recording, path: Path, keep: slice = slice(None), edit: Edit | None = None
) -> Path:
    """``good`` cut to ``keep`` and changed by ``edit``, written as a CSV at ``path``."""
    channels = {k: v[keep].copy() for k, v in good.channels.items()}
    if edit is not None:
        edit(channels)
    return _write_csv(path, good.t_s[keep].copy(), channels)


def _fails(argv_csv: Path, out: Path, capsys: pytest.CaptureFixture[str], *needles: str) -> None:
    assert main(["twin", "fit", str(argv_csv), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err
    assert not out.exists()
    assert not list(out.parent.glob(f".{out.name}*"))


@pytest.mark.slow
def test_missing_column(
    identify_csv: Path, workdir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lines = identify_csv.read_text().splitlines()
    drop = lines[0].split(",").index("ring_pressure_b_kpa")
    cut = "\n".join(",".join(c for j, c in enumerate(ln.split(",")) if j != drop) for ln in lines)
    path = workdir / "missing.csv"
    path.write_text(cut + "\n")
    _fails(path, workdir / "m.toml", capsys, str(path), "missing column ring_pressure_b_kpa")


@pytest.mark.slow
def test_too_short(good: Recording, workdir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _variant(good, workdir / "short.csv", keep=slice(0, 3000))
    _fails(path, workdir / "s.toml", capsys, str(path), "at least 60 s")


@pytest.mark.slow
def test_no_excitation_on_a_finger(
    good: Recording, workdir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    def edit(ch: dict[str, np.ndarray]) -> None:
        ch["command_b_kpa"][:, 3] = 0.0

    path = _variant(good, workdir / "quiet.csv", edit=edit)
    _fails(path, workdir / "q.toml", capsys, "finger ring", "ring_command_b_kpa", "10 kPa")


@pytest.mark.slow
def test_nan_stretch(good: Recording, workdir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    def edit(ch: dict[str, np.ndarray]) -> None:
        ch["measured_rad"][5000:5050, 1] = np.nan

    path = _variant(good, workdir / "gap.csv", edit=edit)
    _fails(path, workdir / "g.toml", capsys, str(path), "index_measured_rad", "0.5 s", "0.1 s")


@pytest.mark.slow
def test_short_nan_gaps_are_bridged(good: Recording, workdir: Path) -> None:
    def edit(ch: dict[str, np.ndarray]) -> None:
        ch["measured_rad"][5000:5005, 1] = np.nan
        ch["pressure_a_kpa"][6000:6003, 1] = np.nan

    rec = read_recording(_variant(good, workdir / "small-gap.csv", edit=edit))
    assert np.isnan(rec.channels["measured_rad"][5002, 1])


@pytest.mark.slow
def test_a_loop_late_by_a_few_periods_is_usable(good: Recording, workdir: Path) -> None:
    # Four periods missing (a real-time loop 50 ms late once, the valves holding their
    # command meanwhile): usable; a second missing (test_unusable_sample_rate) is not.
    rows = np.r_[0:4000, 4004 : good.t_s.shape[0]]
    channels = {k: v[rows] for k, v in good.channels.items()}
    rec = read_recording(_write_csv(workdir / "late.csv", good.t_s[rows], channels))
    check_recording(rec)
    assert float(np.max(np.diff(rec.t_s))) == pytest.approx(0.05, abs=1e-6)


@pytest.mark.slow
def test_a_ripple_peak_while_vented_is_not_pressure(good: Recording, workdir: Path) -> None:
    # A vented chamber's sensor reads its ripple clipped at 0: a 7 kPa peak in the first
    # samples is not a pressurised chamber.
    def edit(ch: dict[str, np.ndarray]) -> None:
        ch["pressure_a_kpa"][1:4, 4] = 7.0

    check_recording(read_recording(_variant(good, workdir / "ripple.csv", edit=edit)))


@pytest.mark.slow
def test_a_recording_that_starts_pressurised(
    good: Recording, workdir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    def edit(ch: dict[str, np.ndarray]) -> None:
        ch["pressure_a_kpa"][:200, 4] = 40.0

    path = _variant(good, workdir / "pressurised.csv", edit=edit)
    _fails(
        path, workdir / "p.toml", capsys, "little_pressure_a_kpa", "40 kPa (median)", "start vented"
    )


@pytest.mark.slow
def test_missing_command(
    good: Recording, workdir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    def edit(ch: dict[str, np.ndarray]) -> None:
        ch["command_a_kpa"][700, 0] = np.nan

    path = _variant(good, workdir / "nocmd.csv", edit=edit)
    _fails(path, workdir / "c.toml", capsys, "thumb_command_a_kpa", "every command")


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "keep", "needle"),
    [("slow.csv", slice(None, None, 5), "sampled at 20 Hz"), ("holes.csv", None, "a gap of")],
)
def test_unusable_sample_rate(
    good: Recording,
    workdir: Path,
    capsys: pytest.CaptureFixture[str],
    name: str,
    keep: slice | None,
    needle: str,
) -> None:
    if keep is None:
        rows = np.r_[0:4000, 4100 : good.t_s.shape[0]]  # one second missing
        channels = {k: v[rows] for k, v in good.channels.items()}
        path = _write_csv(workdir / name, good.t_s[rows], channels)
    else:
        path = _variant(good, workdir / name, keep=keep)
    _fails(path, workdir / f"{name}.toml", capsys, str(path), needle)


def test_not_a_csv(workdir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = workdir / "plant.csv"
    path.write_text("hello\n1,2\n")
    _fails(path, workdir / "n.toml", capsys, str(path), "missing column t_s")
    with pytest.raises(RecordingError, match="cannot read"):
        read_recording(workdir / "absent.csv")
