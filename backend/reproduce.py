"""``pamdash bench reproduce``: Figures 15-18 and Table 3 of the paper, on the twin.

Runs of 2000 s at dt = 0.01 s as in Section 4.3; plots as PNG (line styles
differ, so they read in black and white), Table 3 as Markdown, every number
as JSON.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from pamcore.metrics import WINDOW_S
from pamcore.parameters import FINGERS, TABLE3_TRACKING_ERROR_RAD
from pamcore.plant_config import PlantConfig
from pamcore.simulation import TrackingRun
from pamcore.tracking import TrackingExperiment, statistics_dict

NODE_COUNTS = (5, 10, 15, 20)
ALGORITHMS = ("pamdash", "rbfnno", "rbfnn", "pid", "fuzzy-pid", "bpnn", "rbfnno-ff")
STYLES = ("-", "--", ":", "-.", (0, (5, 1, 1, 1, 1, 1)), (0, (1, 3)), (0, (3, 1, 1, 1)))
SINGLE_PAM = "index"
"""Figures 15-17 control one PAM; we show the index finger's (120 mm)."""


def _window(run: TrackingRun, which: str) -> slice:
    n = round(WINDOW_S / (run.t_s[1] - run.t_s[0]))
    return slice(0, n) if which == "initial" else slice(len(run.t_s) - n, len(run.t_s))


def _tracking_figure(runs: dict[str, TrackingRun], which: str, title: str, path: Path) -> None:
    finger = FINGERS.index(SINGLE_PAM)
    fig, (ax_angle, ax_err) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    first = next(iter(runs.values()))
    w = _window(first, which)
    ax_angle.plot(
        first.t_s[w], first.desired_rad[w, finger], color="black", lw=2.0, label="desired"
    )
    for (label, run), style in zip(runs.items(), STYLES, strict=False):
        ax_angle.plot(run.t_s[w], run.measured_rad[w, finger], ls=style, lw=1.2, label=label)
        ax_err.plot(
            run.t_s[w],
            run.desired_rad[w, finger] - run.measured_rad[w, finger],
            ls=style,
            lw=1.2,
            label=label,
        )
    ax_angle.set_ylabel("bending angle / rad")
    ax_err.set_ylabel("error / rad")
    ax_err.set_xlabel("time / s")
    ax_angle.set_title(title)
    ax_angle.legend(loc="upper right", fontsize=8, ncol=2)
    for ax in (ax_angle, ax_err):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _passive_figure(run: TrackingRun, path: Path) -> None:
    fig, axes = plt.subplots(len(FINGERS), 2, figsize=(11, 11), sharex=True)
    w = slice(len(run.t_s) - round(50.0 / (run.t_s[1] - run.t_s[0])), len(run.t_s))
    for i, name in enumerate(FINGERS):
        ax_a, ax_e = axes[i]
        ax_a.plot(run.t_s[w], run.desired_rad[w, i], color="black", lw=2.0, label="desired")
        ax_a.plot(run.t_s[w], run.measured_rad[w, i], ls="--", lw=1.2, label="measured")
        ax_e.plot(run.t_s[w], run.desired_rad[w, i] - run.measured_rad[w, i], lw=1.0)
        ax_a.set_ylabel(f"{name} / rad")
        ax_e.set_ylabel("error / rad")
        for ax in (ax_a, ax_e):
            ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[0, 0].set_title("angle tracking (last 50 s)")
    axes[0, 1].set_title("tracking error")
    axes[-1, 0].set_xlabel("time / s")
    axes[-1, 1].set_xlabel("time / s")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _table3(passive: dict[str, dict[str, dict[str, object]]]) -> str:
    rows = [
        "| Finger | Max error / rad (paper · twin) | Mean error / rad (paper · twin) "
        "| RMSE / rad (paper · twin) | twin / paper |",
        "|---|---|---|---|---|",
    ]
    for name in FINGERS:
        s = passive["rbfnno"][name]["stable"]
        assert isinstance(s, dict)
        ours = (s["max_error_rad"], s["mean_error_rad"], s["rmse_rad"])
        paper = TABLE3_TRACKING_ERROR_RAD[name]
        cells = [f"{p:.4f} · {float(str(o)):.4f}" for p, o in zip(paper, ours, strict=True)]
        ratio = " / ".join(f"{float(str(o)) / p:.2f}" for p, o in zip(paper, ours, strict=True))
        rows.append(f"| {name} | {' | '.join(cells)} | {ratio} |")
    rows += ["", "Stable-window mean error / rad of every controller on the passive protocol:", ""]
    rows.append("| Finger | " + " | ".join(passive) + " |")
    rows.append("|---|" + "---|" * len(passive))
    for name in FINGERS:
        vals = " | ".join(
            f"{float(str(passive[c][name]['stable']['mean_error_rad'])):.4f}"  # type: ignore[index]
            for c in passive
        )
        rows.append(f"| {name} | {vals} |")
    return "\n".join(rows) + "\n"


def reproduce(out: Path, duration_s: float = 2000.0) -> Iterator[str]:
    """Run every experiment and write the figures, ``table3.md`` and ``results.json``.

    Yields one progress line per run.
    """
    out.mkdir(parents=True, exist_ok=True)
    plant = PlantConfig.paper_twin()
    results: dict[str, object] = {"duration_s": duration_s, "dt_s": 0.01}

    def run(controller: str, trajectory: str, nodes: int = 10) -> TrackingRun:
        return TrackingExperiment(controller, plant, trajectory, duration_s, 0.01, nodes).run()

    def report(label: str, runs: dict[str, TrackingRun]) -> Iterator[str]:
        for name, r in runs.items():
            yield f"{label:<11} {name:<20} {r.wall_s:6.2f} s wall"

    by_nodes = {f"RBFNNO, {n} nodes": run("rbfnno", "paper-sine", n) for n in NODE_COUNTS}
    yield from report("paper-sine", by_nodes)
    _tracking_figure(
        by_nodes,
        "initial",
        "Fig. 15: initial tracking (first 20 s) by hidden nodes",
        out / "fig15_nodes_initial.png",
    )
    _tracking_figure(
        by_nodes,
        "stable",
        "Fig. 16: stable tracking (last 20 s) by hidden nodes",
        out / "fig16_nodes_stable.png",
    )
    results["nodes"] = {k: statistics_dict(r.statistics()) for k, r in by_nodes.items()}

    algorithms = {name: run(name, "paper-sine") for name in ALGORITHMS}
    yield from report("paper-sine", algorithms)
    _tracking_figure(
        algorithms,
        "initial",
        "Fig. 17: algorithms compared (first 20 s)",
        out / "fig17_algorithms.png",
    )
    results["paper_sine"] = {k: statistics_dict(r.statistics()) for k, r in algorithms.items()}

    passive_runs = {name: run(name, "passive") for name in ALGORITHMS}
    yield from report("passive", passive_runs)
    _passive_figure(passive_runs["rbfnno"], out / "fig18_passive_fingers.png")
    passive = {k: statistics_dict(r.statistics()) for k, r in passive_runs.items()}
    results["passive"] = passive
    (out / "table3.md").write_text(_table3(passive), encoding="utf-8")
    (out / "results.json").write_text(json.dumps(results, indent=1), encoding="utf-8")
    yield f"wrote {', '.join(sorted(p.name for p in out.iterdir()))} to {out}"
