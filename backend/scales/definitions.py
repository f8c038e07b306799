"""The clinical scales a therapist enters: their items, what each score means, the ranges
that are possible, and where they come from (``docs/assessments.md``, "Clinical scales").

The item wording is pamdash's paraphrase of the published scales, not their text: a
clinic assesses with the scale's own form and manual, and records the scores here.

* **Fugl-Meyer upper extremity, wrist (5 items) and hand (7 items):** Fugl-Meyer AR,
  Jääskö L, Leyman I, Olsson S, Steglind S. The post-stroke hemiplegic patient. 1. A
  method for evaluation of physical performance. Scand J Rehabil Med. 1975;7(1):13-31.
  Scoring (0 cannot, 1 partly, 2 fully, per item) as reviewed by Gladstone DJ, Danells
  CJ, Black SE. The Fugl-Meyer assessment of motor recovery after stroke: a critical
  review of its measurement properties. Neurorehabil Neural Repair. 2002;16(3):232-240.
* **Action Research Arm Test:** Lyle RC. A performance test for assessment of upper
  limb function in physical rehabilitation treatment and research. Int J Rehabil Res.
  1981;4(4):483-492; 19 items scored 0-3, total 0-57.
* **Box and Block Test:** Mathiowetz V, Volland G, Kashman N, Weber K. Adult norms for
  the Box and Block Test of manual dexterity. Am J Occup Ther. 1985;39(6):386-391; blocks
  moved in 60 s, each hand; the box holds 150 blocks.
* **Modified Ashworth Scale:** Bohannon RW, Smith MB. Interrater reliability of a
  modified Ashworth scale of muscle spasticity. Phys Ther. 1987;67(2):206-207; grades 0,
  1, 1+, 2, 3, 4, here for the flexors of each finger.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from pamcore.parameters import FINGERS

ScaleName = Literal["fugl-meyer", "arat", "box-and-block", "modified-ashworth"]
SCALE_TITLES: dict[str, str] = {
    "fugl-meyer": "Fugl-Meyer upper extremity, wrist and hand",
    "arat": "Action Research Arm Test",
    "box-and-block": "Box and Block Test",
    "modified-ashworth": "Modified Ashworth Scale, finger flexors",
}


@dataclass(frozen=True)
class FuglMeyerItem:
    """One item: its key in the API, a short label, and what is asked and scored
    (paraphrased)."""

    key: str
    label: str
    task: str
    scores: tuple[str, str, str]
    """What 0, 1 and 2 mean."""


_STABILITY = (
    "cannot hold the wrist up to 15°",
    "holds it up but gives way to resistance",
    "holds it up against slight resistance",
)
_REPEATED = (
    "no voluntary movement",
    "moves through part of the range",
    "moves through the full range, smoothly",
)
_GRASP = (
    "cannot take the grasp",
    "holds the object, but a tug frees it",
    "holds it against a tug",
)

FUGL_MEYER_WRIST: tuple[FuglMeyerItem, ...] = (
    FuglMeyerItem(
        "stability_elbow_90",
        "Wrist stability, elbow at 90°",
        "forearm pronated, elbow bent to 90°: the patient holds the wrist extended at 15°",
        _STABILITY,
    ),
    FuglMeyerItem(
        "flexion_extension_elbow_90",
        "Wrist flexion and extension, elbow at 90°",
        "in the same position: the patient bends and straightens the wrist repeatedly",
        _REPEATED,
    ),
    FuglMeyerItem(
        "stability_elbow_0",
        "Wrist stability, elbow straight",
        "forearm pronated, elbow straight and the arm a little forward: the patient holds "
        "the wrist extended at 15°",
        _STABILITY,
    ),
    FuglMeyerItem(
        "flexion_extension_elbow_0",
        "Wrist flexion and extension, elbow straight",
        "in the same position: the patient bends and straightens the wrist repeatedly",
        _REPEATED,
    ),
    FuglMeyerItem(
        "circumduction",
        "Wrist circumduction",
        "the patient turns the hand in circles at the wrist",
        ("cannot", "jerky or incomplete circles", "complete, smooth circles"),
    ),
)

FUGL_MEYER_HAND: tuple[FuglMeyerItem, ...] = (
    FuglMeyerItem(
        "mass_flexion",
        "Fingers flex together",
        "from extension, the patient closes all fingers at once",
        ("no flexion", "some flexion, not full", "as far as the other hand"),
    ),
    FuglMeyerItem(
        "mass_extension",
        "Fingers extend together",
        "from full flexion, the patient opens all fingers at once",
        ("no extension", "releases part of the way", "as far as the other hand"),
    ),
    FuglMeyerItem(
        "hook_grasp",
        "Hook grasp",
        "knuckles straight, the finger joints bent: the patient hooks onto a handle",
        _GRASP,
    ),
    FuglMeyerItem(
        "thumb_adduction",
        "Thumb adduction grasp",
        "the patient holds a sheet of paper between the thumb and the side of the index",
        _GRASP,
    ),
    FuglMeyerItem(
        "pincer_grasp",
        "Pincer grasp",
        "the patient holds a pencil between the pads of the thumb and the index",
        _GRASP,
    ),
    FuglMeyerItem(
        "cylinder_grasp",
        "Cylinder grasp",
        "the patient holds a small can or cylinder with the palm and fingers around it",
        _GRASP,
    ),
    FuglMeyerItem(
        "spherical_grasp",
        "Spherical grasp",
        "the patient holds a ball about the size of a tennis ball, fingers spread around it",
        _GRASP,
    ),
)

FUGL_MEYER_PARTS: dict[str, tuple[FuglMeyerItem, ...]] = {
    "wrist": FUGL_MEYER_WRIST,
    "hand": FUGL_MEYER_HAND,
}
FUGL_MEYER_ITEM_MAX = 2
FUGL_MEYER_WRIST_MAX = FUGL_MEYER_ITEM_MAX * len(FUGL_MEYER_WRIST)
FUGL_MEYER_HAND_MAX = FUGL_MEYER_ITEM_MAX * len(FUGL_MEYER_HAND)


def fugl_meyer_totals(scores: dict[str, Any]) -> dict[str, int]:
    """The sums of stored Fugl-Meyer scores: ``wrist_total`` (0-10), ``hand_total``
    (0-14) and ``total`` (0-24)."""
    wrist, hand = sum(scores["wrist"].values()), sum(scores["hand"].values())
    return {"wrist_total": wrist, "hand_total": hand, "total": wrist + hand}


ARAT_MAX = 57
"""19 items, 0-3 each (Lyle 1981)."""
BOX_AND_BLOCK_MAX = 150
"""Blocks in the box: nobody moves more in 60 s (healthy adults move about 60-90)."""
BOX_AND_BLOCK_DURATION_S = 60.0

MasGrade = Literal["0", "1", "1+", "2", "3", "4"]
MAS_GRADES: tuple[str, ...] = ("0", "1", "1+", "2", "3", "4")
assert MasGrade.__args__ == MAS_GRADES  # type: ignore[attr-defined]
MAS_MEANING: dict[str, str] = {
    "0": "tone not raised",
    "1": "slightly raised: a catch and release, or a little resistance at the end of the range",
    "1+": "slightly raised: a catch, then a little resistance through less than half the range",
    "2": "clearly raised through most of the range, the finger still moved easily",
    "3": "much raised: passive movement is difficult",
    "4": "rigid in flexion or extension",
}
MAS_FINGERS: tuple[str, ...] = FINGERS
