"""Plant files: every bad field is refused with its name and range."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import pytest

from pamcore.exceptions import ParameterError
from pamcore.parameters import FINGERS
from pamcore.plant_config import PlantConfig

TWIN = Path(__file__).resolve().parents[1] / "examples" / "plants" / "paper-twin.toml"


def twin_data() -> dict[str, Any]:
    return tomllib.loads(TWIN.read_text(encoding="utf-8"))


def test_example_file_is_the_packaged_default() -> None:
    assert PlantConfig.load(TWIN).fingers == PlantConfig.paper_twin().fingers


def test_per_finger_overrides_apply() -> None:
    plant = PlantConfig.paper_twin()
    lengths = dict(zip(FINGERS, plant.column("length_m"), strict=True))
    assert lengths == {"thumb": 0.1, "index": 0.12, "middle": 0.12, "ring": 0.12, "little": 0.1}


@pytest.mark.parametrize(
    ("edit", "field", "says"),
    [
        (lambda d: d["finger_defaults"].pop("mass_kg"), "finger_defaults.mass_kg", "missing"),
        (lambda d: d["finger_defaults"].update(mass_gk=0.1), "finger_defaults.mass_gk", "unknown"),
        (lambda d: d["rig"].update(substeps=0), "rig.substeps", "greater than or equal to 1"),
        (
            lambda d: d["finger_defaults"].update(length_m=float("nan")),
            "finger_defaults.length_m",
            "finite",
        ),
        (
            lambda d: d["finger"]["thumb"].update(mass_kg=-1.0),
            "finger.thumb.mass_kg",
            "greater than 0",
        ),
        (lambda d: d["finger"].update(pinky={}), "finger.pinky", "unknown finger"),
        (lambda d: d.pop("rig"), "rig", "missing section"),
        (
            lambda d: d["finger_defaults"].update(cavity_a_radius_m=0.005),
            "finger_defaults",
            "below radius_m",
        ),
    ],
)
def test_bad_fields_are_named(edit: Any, field: str, says: str) -> None:
    data = twin_data()
    edit(data)
    with pytest.raises(ParameterError) as err:
        PlantConfig.from_mapping(data)
    assert err.value.field == field
    assert says in str(err.value)
    assert "\n" not in str(err.value)


def test_unreadable_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="cannot read"):
        PlantConfig.load(tmp_path / "absent.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[rig\nsubsteps = 4\n", encoding="utf-8")
    with pytest.raises(ParameterError, match="not valid TOML"):
        PlantConfig.load(bad)
