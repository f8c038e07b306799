"""The ``pamdash`` command line.

Errors a user can make (an unknown name, a bad number, a bad plant file) end
in one line on stderr naming what is wrong, and exit code 2; never a traceback.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import signal
import socket
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

from sqlalchemy import Engine
from sqlalchemy.engine import make_url
from sqlalchemy.exc import SQLAlchemyError

from backend.storage.database import DatabaseNotMigratedError
from pamcore.controllers import CONTROLLERS, DEFAULT_CONTROLLER, controller_settings
from pamcore.exceptions import PamcoreError, ParameterError
from pamcore.identification import IDENTIFICATION_MAX_A_KPA, IDENTIFICATION_MAX_B_KPA
from pamcore.metrics import OSCILLATION_CUTOFF_HZ, WINDOW_S
from pamcore.parameters import CHAMBER_A_MAX_KPA, CHAMBER_B_MAX_KPA, FINGERS
from pamcore.plant_config import PlantConfig
from pamcore.robustness import robustness
from pamcore.tracking import (
    TRAJECTORIES,
    TrackingExperiment,
    stable_window_s,
    statistics_dict,
    trajectory_named,
)

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _number(
    kind: type[float] | type[int], low: float, high: float, *, open_low: bool = False
) -> Callable[[str], float]:
    """An argparse type: a finite ``kind`` in the range, or an error naming the range."""
    rng = f"{'(' if open_low else '['}{low:g}, {high:g}]"
    what = "an integer" if kind is int else "a number"

    def parse(text: str) -> float:
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {what} in {rng}, got {text!r}") from None
        if not (math.isfinite(v) and (v > low if open_low else v >= low) and v <= high):
            raise argparse.ArgumentTypeError(f"must be {what} in {rng}, got {text!r}")
        return v

    return parse


POSITIVE_SECONDS = _number(float, 0.0, 1e6, open_low=True)


def _setting(text: str) -> tuple[str, float]:
    """An argparse type for ``--set NAME=VALUE``: the name and a finite number (the name
    and the range are checked against the controller's settings once it is known)."""
    name, sep, value = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"must be NAME=VALUE, got {text!r}")
    try:
        number = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name}: must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise argparse.ArgumentTypeError(f"{name}: must be a finite number, got {value!r}")
    return name, number


def _add_set(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--set",
        type=_setting,
        action="append",
        default=[],
        metavar="NAME=VALUE",
        dest="overrides",
        help="change one of the controller's documented settings (repeatable; docs/bench.md)",
    )


def _overrides(args: argparse.Namespace) -> dict[str, float]:
    """The ``--set`` overrides, checked against the controller's settings (names, ranges).

    Raises:
        ParameterError: a setting given twice, unknown, or out of range.
    """
    overrides: dict[str, float] = {}
    for name, value in args.overrides:
        if name in overrides:
            raise ParameterError(name, "given twice with --set")
        overrides[name] = value
    controller_settings(args.controller, overrides)
    return overrides


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="pamdash", description=__doc__.splitlines()[0] if __doc__ else None)
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    bench = commands.add_parser("bench", help="benchmarks of the controllers on the digital twin")
    bench_cmds = bench.add_subparsers(dest="bench_command", required=True, parser_class=_Parser)

    tracking = bench_cmds.add_parser("tracking", help="one tracking run, per-finger statistics")
    tracking.add_argument(
        "--controller",
        required=True,
        choices=[*CONTROLLERS, "default"],
        help=f"a controller, or default ({DEFAULT_CONTROLLER})",
    )
    tracking.add_argument("--nodes", type=_number(int, 1, 1000), default=10)
    tracking.add_argument("--finger", choices=[*FINGERS, "all"], default="all")
    tracking.add_argument("--trajectory", choices=list(TRAJECTORIES), default="paper-sine")
    tracking.add_argument(
        "--duration",
        type=POSITIVE_SECONDS,
        default=2000.0,
        help="simulated seconds (default 2000, as the paper)",
    )
    tracking.add_argument(
        "--dt",
        type=_number(float, 0.0, 1.0, open_low=True),
        default=0.01,
        help="control period, s (default 0.01, as the paper)",
    )
    tracking.add_argument(
        "--plant",
        type=Path,
        default=None,
        help="plant TOML file (default: the calibrated paper twin)",
    )
    tracking.add_argument("--seed", type=_number(int, 0, 2**63 - 1), default=0)
    tracking.add_argument("--json", action="store_true", help="print one JSON object")
    tracking.add_argument(
        "--samples",
        type=Path,
        default=None,
        metavar="FILE.csv",
        help="also write every step as the session samples CSV",
    )
    tracking.add_argument(
        "--supervised",
        action="store_true",
        help="step the loop through the safety supervisor on the simulated "
        "glove, as a session does, and report its alarms",
    )
    _add_set(tracking)

    robust = bench_cmds.add_parser(
        "robustness", help="a seeded Monte-Carlo family of plants, passive protocol"
    )
    robust.add_argument("--controller", required=True, choices=[*CONTROLLERS, "default"])
    robust.add_argument("--plants", type=_number(int, 1, 100_000), default=200)
    robust.add_argument("--seed", type=_number(int, 0, 2**63 - 1), default=0)
    robust.add_argument("--plant", type=Path, default=None, help="base plant TOML file")
    robust.add_argument("--json", action="store_true", help="print one JSON object")
    robust.add_argument(
        "--hand-model",
        choices=["identify", "nominal"],
        default="identify",
        help="identify each hand first, as a session does (default), or "
        "start from the nominal model",
    )
    _add_set(robust)

    sweep = bench_cmds.add_parser(
        "sweep",
        help="quasi-static pressure sweeps: range reached (Table 2) and the hysteresis loop",
    )
    sweep.add_argument(
        "--plant",
        type=Path,
        default=None,
        help="plant TOML file (default: the calibrated paper twin)",
    )
    sweep.add_argument("--finger", choices=[*FINGERS, "all"], default="all")
    sweep.add_argument("--json", action="store_true", help="print one JSON object")

    identify = bench_cmds.add_parser(
        "identify",
        help="record the identification protocol on a twin, through the safety supervisor",
    )
    identify.add_argument(
        "--plant",
        type=Path,
        default=None,
        help="plant TOML file (default: the calibrated paper twin)",
    )
    identify.add_argument("--seed", type=_number(int, 0, 2**63 - 1), default=0)
    identify.add_argument(
        "--samples",
        type=Path,
        required=True,
        help="CSV file to write, in the session samples' columns",
    )

    reproduce = bench_cmds.add_parser("reproduce", help="regenerate Figures 15-18 and Table 3")
    reproduce.add_argument("--out", type=Path, required=True, help="output directory")
    reproduce.add_argument("--duration", type=POSITIVE_SECONDS, default=2000.0)

    twin = commands.add_parser("twin", help="the digital twin")
    twin_cmds = twin.add_subparsers(dest="twin_command", required=True, parser_class=_Parser)
    fit = twin_cmds.add_parser(
        "fit", help="fit a plant TOML to session recordings (identification sessions' samples CSV)"
    )
    fit.add_argument("recordings", type=Path, nargs="+", metavar="RECORDING.csv")
    fit.add_argument("--out", type=Path, required=True, help="plant TOML file to write")
    fit.add_argument(
        "--base",
        type=Path,
        default=None,
        help="plant TOML whose geometry and "
        "unfitted fields are kept (default: the calibrated paper twin)",
    )
    fit.add_argument("--json", action="store_true", help="print the fit's report as JSON")

    glove = commands.add_parser("glove", help="tools for the serial glove")
    glove_cmds = glove.add_subparsers(dest="glove_command", required=True, parser_class=_Parser)
    emulate = glove_cmds.add_parser("emulate", help="emulate the glove's firmware on a pty")
    emulate.add_argument(
        "--plant",
        type=Path,
        default=None,
        help="plant TOML file (default: the calibrated paper twin)",
    )
    emulate.add_argument("--seed", type=_number(int, 0, 2**63 - 1), default=0)
    emulate.add_argument(
        "--rate",
        type=_number(float, 0.0, 10_000.0, open_low=True),
        default=1000.0,
        help="frames per second, Hz (default 1000)",
    )
    glove_id = glove_cmds.add_parser(
        "identify",
        help="record the identification protocol on the serial glove worn by "
        "a patient, through the safety supervisor (Ctrl-C vents, keeps what was recorded)",
    )
    glove_id.add_argument("--port", required=True, help="the glove's serial device")
    glove_id.add_argument("--baudrate", type=_number(int, 9600, 12_000_000), default=1_000_000)
    glove_id.add_argument(
        "--samples",
        type=Path,
        required=True,
        metavar="FILE.csv",
        help="CSV file to write, in the session samples' columns",
    )
    for chamber, cap, top in (
        ("a", CHAMBER_A_MAX_KPA, IDENTIFICATION_MAX_A_KPA),
        ("b", CHAMBER_B_MAX_KPA, IDENTIFICATION_MAX_B_KPA),
    ):
        glove_id.add_argument(
            f"--max-{chamber}-kpa",
            type=_number(float, 10.0, cap),
            default=top,
            help=f"chamber {chamber.upper()}'s top, kPa (default {top:g})",
        )
    for edge in ("flexion", "extension"):
        glove_id.add_argument(
            f"--{edge}-rad",
            type=_number(float, 0.0, 2.5),
            nargs=5,
            default=None,
            metavar="RAD",
            help=f"the patient's {edge} range, thumb to little, rad (default: Table 2's)",
        )
    glove_id.add_argument(
        "--seed",
        type=_number(int, 0, 2**31 - 1),
        default=0,
        help="seed of the validation part's levels",
    )

    db = commands.add_parser("db", help="the database")
    db_cmds = db.add_subparsers(dest="db_command", required=True, parser_class=_Parser)
    db_cmds.add_parser(
        "upgrade",
        help="migrate the database to this version (DATABASE_URL, "
        "or an SQLite file in PAMDASH_DATA_DIR, default ./data)",
    )

    serve = commands.add_parser("serve", help="run the server (API, dashboard, 3D hand)")
    serve.add_argument("--host", default=None, help="address to listen on (default 127.0.0.1)")
    serve.add_argument(
        "--port", type=_number(int, 1, 65535), default=None, help="port (default 8000)"
    )
    serve.add_argument(
        "--demo", action="store_true", help="also create a demo therapist and a demo patient"
    )

    users = commands.add_parser("users", help="accounts")
    users_cmds = users.add_subparsers(dest="users_command", required=True, parser_class=_Parser)
    create = users_cmds.add_parser(
        "create",
        help="create an account; its password is generated and printed once, or read from stdin",
    )
    create.add_argument("--username", required=True)
    create.add_argument("--full-name", required=True)
    create.add_argument("--role", choices=["admin", "therapist"], required=True)
    create.add_argument(
        "--password-stdin",
        action="store_true",
        help="read the password from the first line of stdin",
    )
    return parser


def _tracking(args: argparse.Namespace) -> int:
    overrides = _overrides(args)
    plant = PlantConfig.paper_twin() if args.plant is None else PlantConfig.load(args.plant)
    experiment = TrackingExperiment(
        controller=args.controller,
        plant=plant,
        trajectory=args.trajectory,
        duration_s=args.duration,
        dt_s=args.dt,
        nodes=args.nodes,
        seed=args.seed,
        settings=overrides,
    )
    alarms: list[dict[str, object]] | None = None
    if args.supervised:
        from hardware.supervised import run_supervised  # noqa: PLC0415 - the rig on demand

        # Its alarms are in the output; not also on stderr by logging's last resort.
        logging.getLogger("hardware").addHandler(logging.NullHandler())
        supervised = run_supervised(experiment)
        run, alarms = supervised.run, supervised.alarms_dict()
    else:
        run = experiment.run()
    if args.samples is not None:
        from backend.reports.exports import tracking_block, write_sample_csv  # noqa: PLC0415

        write_sample_csv(args.samples, tracking_block(run))
    stable_s = min(stable_window_s(trajectory_named(args.trajectory)), args.duration)
    stats = statistics_dict(run.statistics(WINDOW_S, stable_s))
    oscillation = run.oscillation(stable_s)
    for name, finger in stats.items():
        finger["oscillation"] = None if oscillation is None else oscillation[name].as_dict()
    if args.finger != "all":
        stats = {args.finger: stats[args.finger]}
    end_s = float(run.t_s[-1] + args.dt)
    windows = {
        "initial_s": [0.0, min(WINDOW_S, end_s)],
        "stable_s": [max(end_s - stable_s, 0.0), end_s],
        "oscillation": f"stable window, error and chamber-A command high-passed at "
        f"{OSCILLATION_CUTOFF_HZ:g} Hz (zero-phase Butterworth)",
    }
    if args.json:
        print(
            json.dumps(
                {
                    "controller": args.controller,
                    "plant": plant.source,
                    "trajectory": args.trajectory,
                    "nodes": args.nodes,
                    "seed": args.seed,
                    "dt": args.dt,
                    "duration_s": args.duration,
                    "settings": overrides,
                    "supervised": args.supervised,
                    "wall_s": run.wall_s,
                    "windows": windows,
                    "fingers": stats,
                    **({} if alarms is None else {"alarms": alarms}),
                }
            )
        )
        return 0
    changed = "".join(f", {k}={v:g}" for k, v in overrides.items())
    how = ", supervised" if args.supervised else ""
    print(
        f"{args.controller}{changed} on {plant.source}, {args.trajectory}, {args.duration:g} s "
        f"at dt {args.dt:g} s, seed {args.seed}{how}: {run.wall_s:.2f} s wall; stable window "
        f"{windows['stable_s'][0]:g}-{end_s:g} s"
    )
    print(f"{'finger':<8}{'window':<9}{'max/rad':>10}{'mean/rad':>10}{'rmse/rad':>10}")
    for name, s in stats.items():
        for window, values in (("whole", s), ("initial", s["initial"]), ("stable", s["stable"])):
            assert isinstance(values, dict)
            print(
                f"{name:<8}{window:<9}{values['max_error_rad']:>10.4f}"
                f"{values['mean_error_rad']:>10.4f}{values['rmse_rad']:>10.4f}"
            )
    print(f"above {OSCILLATION_CUTOFF_HZ:g} Hz, stable window:")
    print(f"{'finger':<8}{'error rms/rad':>14}{'cmd A rms/kPa':>15}{'dominant/Hz':>13}")
    for name, s in stats.items():
        osc = s["oscillation"]
        if isinstance(osc, dict):
            print(
                f"{name:<8}{osc['hf_rms_rad']:>14.4f}{osc['hf_command_rms_kpa']:>15.2f}"
                f"{osc['dominant_hz']:>13.2f}"
            )
        else:
            print(f"{name:<8}  (window too short)")
    if alarms is not None:
        print(f"safety supervisor: {len(alarms)} alarm{'' if len(alarms) == 1 else 's'}")
        for a in alarms:
            print(f"{a['t_s']:>10.2f} s  {a['alarm']:<16}{a['finger'] or '':<8}{a['message']}")
    return 0


def _robustness(args: argparse.Namespace) -> int:
    from tqdm import tqdm  # noqa: PLC0415 - only this command draws a bar

    overrides = _overrides(args)
    base = PlantConfig.paper_twin() if args.plant is None else PlantConfig.load(args.plant)
    name = args.controller
    with tqdm(total=args.plants, unit="plant", file=sys.stderr, disable=None) as bar:

        def advance(_done: int, _total: int) -> None:
            bar.update(1)

        result = robustness(name, args.plants, args.seed, base, advance, overrides, args.hand_model)
    if args.json:
        print(json.dumps(result))
        return 0
    changed = "".join(f", {k}={v:g}" for k, v in overrides.items())
    print(
        f"{name}{changed} on {args.plants} plants (seed {args.seed}), passive protocol "
        f"{result['duration_s']:g} s, stable window the last {result['stable_window_s']:g} s, "
        f"hand model {args.hand_model}"
    )
    print(f"{'finger':<8}{'rmse p50':>10}{'rmse p95':>10}{'ringing':>9}{'overshoot':>11}")
    fingers = result["fingers"]
    assert isinstance(fingers, dict)
    for finger, v in fingers.items():
        print(
            f"{finger:<8}{v['rmse_p50_rad']:>10.4f}{v['rmse_p95_rad']:>10.4f}"
            f"{v['limit_cycle_fraction']:>9.1%}{v['max_overshoot_rad']:>11.4f}"
        )
    return 0


def _plant(path: Path | None) -> PlantConfig:
    return PlantConfig.paper_twin() if path is None else PlantConfig.load(path)


def _write_atomically(path: Path, text: str) -> None:
    """``text`` to ``path`` whole or not at all (a temporary file renamed over it)."""
    tmp = path.with_name(f".{path.name}.partial")
    try:
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise ValueError(f"cannot write {path}: {exc.strerror}") from None


def _sweep(args: argparse.Namespace) -> int:
    from pamcore.sweep import quasi_static_sweep  # noqa: PLC0415

    fingers = quasi_static_sweep(_plant(args.plant)).as_dict()
    if args.finger != "all":
        fingers = {args.finger: fingers[args.finger]}
    if args.json:
        print(json.dumps({"fingers": fingers}))
        return 0
    print(f"{'finger':<8}{'flexion/deg':>12}{'extension/deg':>15}{'gap at 90 kPa/deg':>19}")
    for name, r in fingers.items():
        print(
            f"{name:<8}{math.degrees(r['flexion_at_max_rad']):>12.1f}"
            f"{math.degrees(r['extension_at_max_rad']):>15.1f}"
            f"{math.degrees(r['hysteresis_gap_rad']):>19.1f}"
        )
    return 0


def _identify(args: argparse.Namespace) -> int:
    from tqdm import tqdm  # noqa: PLC0415

    from backend.reports.exports import write_sample_csv  # noqa: PLC0415
    from backend.storage.codec import SampleBlock  # noqa: PLC0415
    from hardware.clock import VirtualClock  # noqa: PLC0415
    from hardware.config import SimulatedGloveConfig  # noqa: PLC0415
    from hardware.drivers.simulated import SimulatedGlove  # noqa: PLC0415
    from hardware.identification import ProtocolStoppedError, record_protocol  # noqa: PLC0415
    from hardware.safety import SafetySupervisor  # noqa: PLC0415
    from pamcore.identification import identification_commands  # noqa: PLC0415

    _plant(args.plant)  # a bad plant file fails here, before anything runs
    schedule = identification_commands(seed=int(args.seed))
    clock = VirtualClock()
    glove = SimulatedGlove(SimulatedGloveConfig(plant=args.plant, seed=int(args.seed)), clock)
    glove.connect()
    supervisor = SafetySupervisor(glove, clock=clock)
    n = schedule.t_s.shape[0]
    with tqdm(
        total=n, desc="identification protocol", unit="period", file=sys.stderr, leave=False
    ) as bar:
        try:
            rec = record_protocol(
                glove,
                supervisor,
                schedule,
                clock,
                str(args.samples),
                progress=lambda k: bar.update(k - bar.n),
            )
        except ProtocolStoppedError as exc:
            raise ValueError(str(exc)) from None
        finally:
            glove.disconnect()
    write_sample_csv(args.samples, SampleBlock(rec.t_s, rec.channels))
    print(f"wrote {n} samples ({schedule.duration_s:g} s) to {args.samples}")
    return 0


def _twin_fit(args: argparse.Namespace) -> int:
    import tomllib  # noqa: PLC0415

    from tqdm import tqdm  # noqa: PLC0415

    from pamcore.identification import (  # noqa: PLC0415
        fit_notes,
        fit_twin,
        plant_toml,
        read_recording,
    )

    base = _plant(args.base)
    recordings = [read_recording(p) for p in args.recordings]
    with tqdm(
        total=len(FINGERS), desc="fitting", unit="finger", file=sys.stderr, leave=False
    ) as bar:
        fit = fit_twin(recordings, base, progress=lambda _finger: bar.update(1))
    header = [
        f"Fitted by `pamdash twin fit` to {', '.join(fit.sources)}",
        f"(base: {base.source}; geometry and every field not marked fitted are the base's).",
        f"Held back: the last {100 * fit.holdout_fraction:g} % of each recording; prediction",
        "RMS there, from the commands (angle rad, chamber pressure kPa):",
        *(
            f"  {name}: {r.holdout_angle_rms_rad:.4f} rad, {r.holdout_pressure_rms_kpa:.2f} kPa"
            + (f"; not determined: {', '.join(r.undetermined)}" if r.undetermined else "")
            for name, r in fit.fingers.items()
        ),
        "Every field is documented in docs/plant.md.",
    ]
    text = plant_toml(fit.plant, header, fit_notes(fit))
    PlantConfig.from_mapping(tomllib.loads(text), str(args.out))  # what is written loads
    _write_atomically(args.out, text)
    if args.json:
        print(json.dumps({"out": str(args.out), **fit.as_dict()}))
        return 0
    print(f"wrote {args.out} ({fit.wall_s:.1f} s)")
    print(f"{'finger':<8}{'angle rms/rad':>14}{'pressure rms/kPa':>18}  not determined")
    for name, r in fit.fingers.items():
        print(
            f"{name:<8}{r.holdout_angle_rms_rad:>14.4f}{r.holdout_pressure_rms_kpa:>18.2f}"
            f"  {', '.join(r.undetermined) or '-'}"
        )
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from backend.reproduce import reproduce  # noqa: PLC0415 - matplotlib only when plotting

    for line in reproduce(args.out, args.duration):
        print(line)
    return 0


def _glove_identify(args: argparse.Namespace) -> int:
    import numpy as np  # noqa: PLC0415

    from backend.reports.exports import write_sample_csv  # noqa: PLC0415
    from backend.storage.codec import SampleBlock  # noqa: PLC0415
    from hardware.clock import MonotonicClock  # noqa: PLC0415
    from hardware.config import SerialGloveConfig, make_driver  # noqa: PLC0415
    from hardware.errors import HardwareError  # noqa: PLC0415
    from hardware.identification import ProtocolStoppedError, record_protocol  # noqa: PLC0415
    from hardware.safety import SafetyLimits, SafetySupervisor  # noqa: PLC0415
    from pamcore.identification import identification_commands  # noqa: PLC0415
    from pamcore.parameters import table2_arrays  # noqa: PLC0415

    flexion, extension = table2_arrays()
    limits = SafetyLimits(
        flexion_limit_rad=flexion if args.flexion_rad is None else np.array(args.flexion_rad),
        extension_limit_rad=extension
        if args.extension_rad is None
        else np.array(args.extension_rad),
    )
    schedule = identification_commands(args.max_a_kpa, args.max_b_kpa, seed=int(args.seed))
    glove = make_driver(SerialGloveConfig(port=args.port, baudrate=args.baudrate))
    try:
        glove.connect()
    except HardwareError as exc:
        raise ValueError(f"the glove on {args.port} did not start: {exc}") from None
    supervisor = SafetySupervisor(glove, limits)
    signal.signal(signal.SIGINT, lambda *_: supervisor.emergency_stop("Ctrl-C"))
    print(
        f"identification protocol on {args.port}: {schedule.duration_s:g} s; Ctrl-C vents",
        flush=True,
    )
    try:
        rec = record_protocol(glove, supervisor, schedule, MonotonicClock(), str(args.samples))
        stopped = None
    except ProtocolStoppedError as exc:
        rec, stopped = exc.recording, str(exc)
    finally:
        glove.disconnect()
    if rec is not None:
        write_sample_csv(args.samples, SampleBlock(rec.t_s, rec.channels))
    n = 0 if rec is None else rec.t_s.shape[0]
    if stopped is not None:
        print(
            f"pamdash: stopped: {stopped}; wrote the {n} samples recorded until then to "
            f"{args.samples}",
            file=sys.stderr,
        )
        return 1
    print(f"wrote {n} samples ({schedule.duration_s:g} s) to {args.samples}")
    return 0


def _glove_emulate(args: argparse.Namespace) -> int:
    from hardware.emulator import GloveEmulator  # noqa: PLC0415 - only this command needs it

    stop = threading.Event()
    # Installed before the emulator starts, so a signal at any point ends in a clean stop.
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda _signum, _frame: stop.set())
    plant = PlantConfig.paper_twin() if args.plant is None else PlantConfig.load(args.plant)
    with GloveEmulator(plant, seed=int(args.seed), rate_hz=args.rate) as emulator:
        print(f"emulating glove on {emulator.device_path}", flush=True)
        stop.wait()
    return 0


def _db_upgrade() -> int:
    from backend.settings import get_settings  # noqa: PLC0415 - database tools on demand
    from backend.storage.database import upgrade  # noqa: PLC0415

    url = get_settings().resolved_database_url()
    try:
        revision = upgrade(url)
    except SQLAlchemyError as exc:
        first = str(exc).strip().splitlines()[0]
        print(f"pamdash: error: cannot migrate the database: {first}", file=sys.stderr)
        return EXIT_USAGE
    shown = make_url(url).render_as_string(hide_password=True)
    print(f"database {shown} is at revision {revision}")
    return 0


def _engine_or_exit() -> Engine:
    from backend.settings import get_settings  # noqa: PLC0415
    from backend.storage.database import make_engine, require_current  # noqa: PLC0415

    engine = make_engine(get_settings().resolved_database_url())
    require_current(engine)
    return engine


def _require_free_stop_port(host: str, port: int) -> None:
    """Raises ValueError if the stop line cannot listen on ``port`` now."""
    try:
        with socket.create_server((host, port)):
            pass
    except OSError as exc:
        why = os.strerror(exc.errno) if exc.errno else str(exc)
        raise ValueError(
            f"port {port} for the emergency stop's line cannot be used ({why}): free it, or set "
            "PAMDASH_STOP_PORT to another port"
        ) from None


def _write_secret(directory: Path, name: str, secret: str) -> Path:
    """Write ``secret`` to a new file only its owner may read (mode 0600)."""
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / name
    path.unlink(missing_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(secret + "\n")
    return path.resolve()


def _serve(args: argparse.Namespace) -> int:
    import uvicorn  # noqa: PLC0415 - the server's stack only for this command

    from backend.app import SERVER_OPTIONS, create_app  # noqa: PLC0415
    from backend.bootstrap import first_start  # noqa: PLC0415
    from backend.settings import get_settings  # noqa: PLC0415

    settings = get_settings()
    if args.host is not None:
        settings.host = args.host
    if args.port is not None:
        settings.port = int(args.port)
    engine = _engine_or_exit()
    if settings.stop_line and settings.stop_port:
        _require_free_stop_port(settings.host, settings.stop_port)
    made = first_start(engine, demo=args.demo)
    engine.dispose()
    print(
        f"pamdash {settings.host}:{settings.port}: open http://{settings.host}:{settings.port}/",
        flush=True,
    )
    if settings.stop_line and settings.stop_port:
        print(
            f"  emergency stop line: http://{settings.host}:{settings.stop_port}/ (docs/api.md)",
            flush=True,
        )
    for account in made:
        if sys.stdout.isatty():  # the terminal that asked: shown there, once
            print(
                f"  new account {account.username!r}, password {account.password!r} "
                "(shown only now: note it)",
                flush=True,
            )
        else:  # a log (docker compose logs, systemd): never the password itself
            path = _write_secret(
                settings.data_dir, f"password-{account.username}.txt", account.password
            )
            print(
                f"  new account {account.username!r}: its password is in {path} "
                "(readable by this user only; delete it once noted)",
                flush=True,
            )
    uvicorn.run(
        create_app(settings),
        host=settings.host,
        port=settings.port,
        log_level="info",
        **SERVER_OPTIONS,
    )
    return 0


def _users_create(args: argparse.Namespace) -> int:
    from sqlalchemy import select  # noqa: PLC0415
    from sqlalchemy.orm import Session  # noqa: PLC0415

    from backend.auth.service import create_user, generate_password  # noqa: PLC0415
    from backend.storage.models import User  # noqa: PLC0415

    engine = _engine_or_exit()
    generated = not args.password_stdin
    password = generate_password() if generated else sys.stdin.readline().rstrip("\n")
    with Session(engine) as db, db.begin():
        if db.scalar(select(User).where(User.username == args.username)) is not None:
            raise ValueError(f"username {args.username!r} is taken")
        create_user(db, args.username, args.full_name, args.role, password)
    print(
        f"created {args.role} {args.username!r}"
        + (f", password {password!r} (shown only now)" if generated else "")
    )
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pamdash`` console script."""
    args = build_parser().parse_args(argv)
    if getattr(args, "controller", None) == "default":
        args.controller = DEFAULT_CONTROLLER
    try:
        if args.command == "bench" and args.bench_command == "tracking":
            return _tracking(args)
        if args.command == "bench" and args.bench_command == "robustness":
            return _robustness(args)
        if args.command == "bench" and args.bench_command == "sweep":
            return _sweep(args)
        if args.command == "bench" and args.bench_command == "identify":
            return _identify(args)
        if args.command == "twin":
            return _twin_fit(args)
        if args.command == "glove" and args.glove_command == "identify":
            return _glove_identify(args)
        if args.command == "glove":
            return _glove_emulate(args)
        if args.command == "db":
            return _db_upgrade()
        if args.command == "serve":
            return _serve(args)
        if args.command == "users":
            return _users_create(args)
        return _reproduce(args)
    except (PamcoreError, KeyError, ValueError, DatabaseNotMigratedError) as exc:
        message = exc.args[0] if isinstance(exc, KeyError) else str(exc)
        print(f"pamdash: error: {message}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
