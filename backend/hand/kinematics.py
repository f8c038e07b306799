"""The 3D hand's forward kinematics in numpy: one bending angle per finger and the
patient's finger lengths give the pose of every segment.

The glove measures **one** bending angle per finger (a flex sensor over the whole
finger, ``hardware.driver.SensorFrame.angles_rad``, positive flexes). A strip lying
along a chain of joints bends by the sum of the joint angles, so the angle is shared
out over the three joints of each finger by fixed fractions that add up to one
(:data:`JOINT_FRACTIONS`). Each finger length is split into three segments by fixed
ratios (:data:`PHALANX_FRACTIONS`). Both are display approximations, not
measurements of the patient: the view shows what the glove is doing, it does not
claim the patient's joints moved exactly so.

Frames and units. Metres, radians, quaternions ``(w, x, y, z)``. The hand frame is
that of a right hand lying palm down: ``x`` from the wrist towards the fingertips,
``y`` towards the thumb, ``z`` out of the back of the hand (viser's default up axis),
origin at the centre of the palm. Flexion is a positive rotation about each
segment's own ``y`` axis, which turns the segment's ``x`` axis towards ``-z``, the
palm side. The left hand is the mirror image in the ``x-z`` plane (``y -> -y``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from pamcore.exceptions import ParameterError
from pamcore.parameters import N_FINGERS

FloatArray = npt.NDArray[np.float64]
Side = Literal["left", "right"]

SEGMENTS: tuple[str, ...] = ("proximal", "middle", "distal")
"""Segment order along a finger. For the four fingers the joints at their proximal
ends are MCP, PIP and DIP; for the thumb they are CMC, MCP and IP (its three
segments are the metacarpal and the two phalanges)."""

N_SEGMENTS = len(SEGMENTS)

JOINT_FRACTIONS: FloatArray = np.array(
    [
        [0.20, 0.35, 0.45],  # thumb: CMC, MCP, IP
        [0.33, 0.40, 0.27],  # index: MCP, PIP, DIP
        [0.33, 0.40, 0.27],  # middle
        [0.33, 0.40, 0.27],  # ring
        [0.33, 0.40, 0.27],  # little
    ]
)
"""Share of the measured bending angle taken by each joint, ``(5, 3)``, rows sum to 1.

Fingers: DIP = 2/3 PIP, the coupling of the interphalangeal joints in unloaded
flexion that hand-animation models use (Rijpkema & Girard 1991); MCP takes the rest.
The result, 0.33 / 0.40 / 0.27, is close to the joints' normal ranges of motion
(about 90°, 110° and 80°, i.e. 0.32 / 0.39 / 0.29), so at Table 2's largest
flexion (120°, middle finger) the joints sit at 40°, 48° and 32°, each inside its
range. Thumb: roughly proportional to its normal ranges (CMC flexion 15–50°, MCP
50–60°, IP 80°): at Table 2's 89° that is 18°, 31° and 40°.
"""

# Segment lengths as fractions of hand length, after Buchholz, Armstrong & Goldstein
# (1992), "Anthropometric data for describing the kinematics of the human hand",
# Ergonomics 35(3): thumb metacarpal + phalanges, then proximal, middle and distal
# phalanges of the fingers. Only their ratios within a finger are used.
_SEGMENT_OF_HAND_LENGTH = np.array(
    [
        [0.251, 0.196, 0.158],
        [0.245, 0.143, 0.097],
        [0.266, 0.170, 0.108],
        [0.244, 0.165, 0.107],
        [0.204, 0.117, 0.093],
    ]
)
PHALANX_FRACTIONS: FloatArray = _SEGMENT_OF_HAND_LENGTH / _SEGMENT_OF_HAND_LENGTH.sum(
    axis=1, keepdims=True
)
"""Share of each finger length taken by each segment, ``(5, 3)``, rows sum to 1
(index: 0.51 / 0.29 / 0.20)."""

DEFAULT_FINGER_LENGTHS_MM: FloatArray = 1000.0 * 0.190 * _SEGMENT_OF_HAND_LENGTH.sum(axis=1)
"""Finger lengths of a 190 mm adult hand, mm (thumb 115, index 92, middle 103, ring 98,
little 79): joint centre of the first joint to the fingertip; CMC to tip for the thumb."""

FINGER_LENGTH_RANGE_MM = (20.0, 250.0)
"""Finger lengths accepted, mm: generous bounds that still catch metres or cm."""

# Proportions of the drawn hand, relative to the middle finger's length. A 190 mm hand
# has a palm about 88 mm long (wrist crease to MCP), 85 mm wide and 30 mm thick.
_PALM_LENGTH_PER_MIDDLE = 0.85
_PALM_WIDTH_PER_MIDDLE = 0.82
_PALM_THICKNESS_PER_MIDDLE = 0.28
_FINGER_WIDTH_PER_MIDDLE = 0.175
_FINGER_WIDTH_SCALE = np.array([1.25, 1.0, 1.0, 0.95, 0.85])
# Each phalanx narrows towards its tip: the radius at its distal joint is this share of
# the radius at its proximal one (one ratio for all, so one tapered cylinder mesh serves).
SEGMENT_TAPER = 0.88
# MCP joints: along the distal edge of the palm (slightly arched), evenly across it.
_MCP_X_OFFSET_PER_PALM_LENGTH = np.array([0.0, 0.02, -0.01, -0.07])
_MCP_Y_PER_PALM_WIDTH = np.array([0.375, 0.125, -0.125, -0.375])
# Thumb CMC: near the wrist on the thumb side, a little towards the palm; the thumb
# points 30° away from the index finger and is rolled 60° about its own axis so that it
# flexes across the palm (towards -y and -z) rather than straight down.
_THUMB_CMC_PER_PALM = np.array([-0.30, 0.42, -0.15])  # of length, width, thickness
_THUMB_SPREAD_RAD = np.deg2rad(30.0)
_THUMB_ROLL_RAD = np.deg2rad(-60.0)


@dataclass(frozen=True)
class HandGeometry:
    """Dimensions of a drawn right hand, metres.

    Attributes:
        phalanx_lengths_m: ``(5, 3)`` joint-to-joint length of each segment.
        joint_radii_m: ``(5, 4)`` radius of the finger at each joint and at the tip
            (each segment's proximal radius; the next is :data:`SEGMENT_TAPER` of it).
        palm_size_m: ``(3,)`` the palm's extent (length, width, thickness).
        base_positions_m: ``(5, 3)`` first joint of each finger (MCP; CMC for the thumb).
        base_wxyzs: ``(5, 4)`` orientation of each finger when straight.
        base_x_axes: ``(5, 3)`` unit vector along each straight finger (distal).
        base_z_axes: ``(5, 3)`` unit vector out of each straight finger's back (dorsal).
    """

    phalanx_lengths_m: FloatArray
    joint_radii_m: FloatArray
    palm_size_m: FloatArray
    base_positions_m: FloatArray
    base_wxyzs: FloatArray
    base_x_axes: FloatArray
    base_z_axes: FloatArray


@dataclass(frozen=True)
class HandPose:
    """Poses of the 15 finger segments, in the hand frame (metres, quaternions wxyz).

    Attributes:
        joint_positions_m: ``(5, 3, 3)`` the joint at each segment's proximal end
            (MCP, PIP, DIP; CMC, MCP, IP for the thumb).
        segment_positions_m: ``(5, 3, 3)`` each segment's centre, where its box sits.
        segment_wxyzs: ``(5, 3, 4)`` each segment's orientation (its ``x`` axis points
            along the segment, distally).
        fingertip_positions_m: ``(5, 3)`` the distal end of each finger.
    """

    joint_positions_m: FloatArray
    segment_positions_m: FloatArray
    segment_wxyzs: FloatArray
    fingertip_positions_m: FloatArray


def _quat_multiply(a: FloatArray, b: FloatArray) -> FloatArray:
    """Hamilton product of quaternions ``(..., 4)`` (wxyz), broadcasting."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def _quat_to_matrix(q: FloatArray) -> FloatArray:
    """Rotation matrices ``(..., 3, 3)`` of unit quaternions ``(..., 4)`` (wxyz)."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def _validated_lengths_mm(finger_lengths_mm: npt.ArrayLike) -> FloatArray:
    lengths = np.asarray(finger_lengths_mm, dtype=np.float64)
    low, high = FINGER_LENGTH_RANGE_MM
    if lengths.shape != (N_FINGERS,):
        raise ParameterError(
            "finger_lengths_mm", f"must have shape ({N_FINGERS},), got {lengths.shape}"
        )
    if not (np.all(np.isfinite(lengths)) and np.all((lengths >= low) & (lengths <= high))):
        raise ParameterError(
            "finger_lengths_mm",
            f"must be finite lengths in [{low:g}, {high:g}] mm, got {lengths.tolist()}",
        )
    return lengths


def validated_side(side: str) -> Side:
    if side == "right":
        return "right"
    if side == "left":
        return "left"
    raise ParameterError("side", f"must be 'left' or 'right', got {side!r}")


def hand_geometry(finger_lengths_mm: npt.ArrayLike) -> HandGeometry:
    """Dimensions of the drawn right hand for the given finger lengths.

    Args:
        finger_lengths_mm: ``(5,)`` in :data:`pamcore.parameters.FINGERS` order, mm,
            from the first joint to the fingertip (MCP to tip; CMC to tip for the thumb).
            The palm and the widths scale with the middle finger.

    Raises:
        ParameterError: if the shape is not ``(5,)`` or a length is outside
            :data:`FINGER_LENGTH_RANGE_MM`.
    """
    lengths_m = _validated_lengths_mm(finger_lengths_mm) / 1000.0
    middle_m = lengths_m[2]
    phalanx_m = lengths_m[:, None] * PHALANX_FRACTIONS
    palm = middle_m * np.array(
        [_PALM_LENGTH_PER_MIDDLE, _PALM_WIDTH_PER_MIDDLE, _PALM_THICKNESS_PER_MIDDLE]
    )
    widths = middle_m * _FINGER_WIDTH_PER_MIDDLE * _FINGER_WIDTH_SCALE
    radii = 0.5 * widths[:, None] * SEGMENT_TAPER ** np.arange(N_SEGMENTS + 1)

    base = np.zeros((N_FINGERS, 3))
    base[0] = _THUMB_CMC_PER_PALM * palm
    base[1:, 0] = palm[0] * (0.5 + _MCP_X_OFFSET_PER_PALM_LENGTH)
    base[1:, 1] = palm[1] * _MCP_Y_PER_PALM_WIDTH

    wxyz = np.zeros((N_FINGERS, 4))
    wxyz[:, 0] = 1.0
    spread = np.array([np.cos(_THUMB_SPREAD_RAD / 2), 0.0, 0.0, np.sin(_THUMB_SPREAD_RAD / 2)])
    roll = np.array([np.cos(_THUMB_ROLL_RAD / 2), np.sin(_THUMB_ROLL_RAD / 2), 0.0, 0.0])
    wxyz[0] = _quat_multiply(spread, roll)
    rotations = _quat_to_matrix(wxyz)
    return HandGeometry(
        phalanx_m, radii, palm, base, wxyz, rotations[:, :, 0].copy(), rotations[:, :, 2].copy()
    )


def _mirror_to_left(positions: FloatArray, wxyzs: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Reflect positions and orientations in the x-z plane (right hand -> left hand).

    For the reflection M = diag(1, -1, 1), M R(axis, angle) M = R(-M axis, angle), so
    the quaternion (w, x, y, z) becomes (w, -x, y, -z).
    """
    mirrored_positions = positions * np.array([1.0, -1.0, 1.0])
    mirrored_wxyzs = wxyzs * np.array([1.0, -1.0, 1.0, -1.0])
    return mirrored_positions, mirrored_wxyzs


def segment_poses(bend_rad: FloatArray, geometry: HandGeometry, side: Side) -> HandPose:
    """Forward kinematics for an already validated geometry (the display path).

    Segment k of a finger is its base frame turned by R_y(phi_k) about its own y axis,
    phi_k the cumulative flexion. Written out rather than composed generally because
    this runs at display rate and small numpy calls cost microseconds each:
    q_base ⊗ (cos h, 0, sin h, 0) = cos h · q_base + sin h · (q_base ⊗ j), and
    R_base R_y(phi) x = cos phi · x_base - sin phi · z_base.
    """
    phi = np.cumsum(JOINT_FRACTIONS * bend_rad[:, None], axis=1)[..., None]  # (5, 3, 1)
    base = geometry.base_wxyzs[:, None, :]
    base_times_j = base[..., [2, 3, 0, 1]] * _TIMES_J_SIGNS
    wxyzs = np.cos(0.5 * phi) * base + np.sin(0.5 * phi) * base_times_j  # (5, 3, 4)
    steps = (
        np.cos(phi) * geometry.base_x_axes[:, None, :]
        - np.sin(phi) * geometry.base_z_axes[:, None, :]
    ) * geometry.phalanx_lengths_m[..., None]  # (5, 3, 3)
    ends = geometry.base_positions_m[:, None, :] + np.cumsum(steps, axis=1)
    joints = ends - steps
    centres = ends - 0.5 * steps
    tips = ends[:, -1]
    if side == "left":
        joints, _ = _mirror_to_left(joints, wxyzs)
        tips, _ = _mirror_to_left(tips, wxyzs)
        centres, wxyzs = _mirror_to_left(centres, wxyzs)
    return HandPose(joints, centres, wxyzs, tips)


# q ⊗ (0, 0, 1, 0) = (-y, -z, w, x) for q = (w, x, y, z).
_TIMES_J_SIGNS = np.array([-1.0, -1.0, 1.0, 1.0])


def finger_segment_poses(
    bend_rad: npt.ArrayLike, finger_lengths_mm: npt.ArrayLike, side: Side
) -> HandPose:
    """Poses of every finger segment for one bending angle per finger.

    Args:
        bend_rad: ``(5,)`` bending angle of each finger, rad, positive flexes, in
            :data:`pamcore.parameters.FINGERS` order. It is shared over the finger's
            joints by :data:`JOINT_FRACTIONS`. A NaN (no reading) gives NaN poses for
            that finger only; a display holds the finger's last pose instead
            (:meth:`HandScene.show` does).
        finger_lengths_mm: ``(5,)`` first joint to fingertip, mm (see :func:`hand_geometry`).
        side: ``"right"`` or ``"left"``; the left hand is the mirror of the right (y -> -y).

    Returns:
        The poses in the hand frame, metres and wxyz quaternions.

    Raises:
        ParameterError: for a wrong shape, an implausible length or an unknown side.
    """
    bend = np.asarray(bend_rad, dtype=np.float64)
    if bend.shape != (N_FINGERS,):
        raise ParameterError("bend_rad", f"must have shape ({N_FINGERS},), got {bend.shape}")
    return segment_poses(bend, hand_geometry(finger_lengths_mm), validated_side(side))
