"""Test-retest spread of the glove assessments on the twin: the same plant and patient,
five seeds (sensor noise, pump ripple, timing), all three tests on five fingers.

Prints, per finger, the mean and the spread (standard deviation, and the largest minus the
smallest) of the active and passive flexion range, the resistance index's static part
(stiffness) and velocity-dependent part, and the extra pressure at each speed; and how long
the assessment took (twin time). ``docs/assessments.md`` quotes the figures.

Run: ``.venv/bin/python benchmarks/assessment_retest.py`` (about 1 minute).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from hardware.assessment import TESTS, make_assessment, run_assessment
from hardware.clock import VirtualClock
from hardware.config import SimulatedGloveConfig, SimulatedPatientConfig
from hardware.drivers.simulated import SimulatedGlove
from hardware.safety import SafetySupervisor
from pamcore.controllers import DEFAULT_CONTROLLER
from pamcore.identification import plant_toml
from pamcore.parameters import FINGERS, N_FINGERS, table2_arrays
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig

SEEDS = range(5)
PATIENT = SimulatedPatientConfig(flexion_capacity_n_m=0.04, extension_capacity_n_m=0.01)


def main() -> None:
    paper = PlantConfig.paper_twin()
    flex, ext = table2_arrays()
    rows: dict[str, list[np.ndarray]] = {}
    took = []
    with tempfile.TemporaryDirectory() as tmp:
        plant_file = Path(tmp) / "paper.toml"
        plant_file.write_text(plant_toml(paper))
        for seed in SEEDS:
            clock = VirtualClock()
            glove = SimulatedGlove(
                SimulatedGloveConfig(plant=plant_file, seed=seed, patient=PATIENT), clock
            )
            glove.connect()
            protocol, _, limits = make_assessment(
                TESTS, flex, ext, np.ones(N_FINGERS, bool), pam_model(paper), DEFAULT_CONTROLLER
            )
            out = run_assessment(
                glove, SafetySupervisor(glove, limits, clock=clock), protocol, clock
            )
            glove.disconnect()
            took.append(clock.now())
            r = [x for x in out.resistance or [] if x is not None]
            assert len(r) == N_FINGERS, out.notes
            for name, values in (
                ("active flexion, rad", out.active_flexion_rad),
                ("passive flexion, rad", out.passive_flexion_rad),
                ("stiffness, N·m/rad", [x.stiffness_n_m_rad for x in r]),
                ("velocity part, N·m·s/rad", [x.velocity_n_m_s_rad for x in r]),
                ("slow, kPa", [x.slow_kpa for x in r]),
                ("fast, kPa", [x.fast_kpa for x in r]),
            ):
                rows.setdefault(name, []).append(np.array(values, dtype=float))
    print(f"{len(SEEDS)} seeds, paper twin, patient {PATIENT.model_dump()}")
    print(f"assessment length (twin time): {min(took):.1f}-{max(took):.1f} s")
    print(f"{'quantity':<26}" + "".join(f"{f:>28}" for f in FINGERS))
    for name, runs in rows.items():
        a = np.array(runs)
        cells = [
            f"{m:.4g} ±{s:.2g} (Δ{d:.2g})"
            for m, s, d in zip(a.mean(0), a.std(0, ddof=1), a.max(0) - a.min(0), strict=True)
        ]
        print(f"{name:<26}" + "".join(f"{c:>28}" for c in cells))


if __name__ == "__main__":
    main()
