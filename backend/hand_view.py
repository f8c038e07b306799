"""The 3D hand: forward kinematics in numpy, drawn by one viser server per glove station.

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

Drawing. A hand a therapist recognises: a rounded palm and, per finger, three
tapered cylinders with a sphere at every joint and at the tip, so each phalanx reads as
a capsule and each joint as a knuckle, in a skin tone, sized from the patient's finger
lengths. The meshes are built here in numpy (a few dozen lines, no mesh library). All
cylinders of one hand are the instances of one batched mesh
(``add_batched_meshes_simple``), all its spheres of another, and the palm is a static
mesh that never moves, so an update of a whole hand is two messages. With one browser
watching at 60 Hz, ``HandScene.show`` costs about 0.7 ms at p50 (2 cores, viser 1.1.1,
``benchmarks/bench_hand_view.py``, figures in ``docs/performance.md``); the same 30
segments as frames updated inside ``atomic()`` cost about 0.9 ms with nobody watching.
"""

from __future__ import annotations

import ipaddress
import threading
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
import viser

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


def _validated_side(side: str) -> Side:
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


def _segment_poses(bend_rad: FloatArray, geometry: HandGeometry, side: Side) -> HandPose:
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
    return _segment_poses(bend, hand_geometry(finger_lengths_mm), _validated_side(side))


MeshArrays = tuple[npt.NDArray[np.float32], npt.NDArray[np.uint32]]
"""Vertices ``(V, 3)`` and outward-facing triangles ``(F, 3)`` of a mesh."""


def _signed_power(values: FloatArray, exponent: float) -> FloatArray:
    return np.sign(values) * np.abs(values) ** exponent


def _grid_faces(rows: int, columns: int) -> npt.NDArray[np.uint32]:
    """Triangles of a ``rows × columns`` vertex grid that wraps around its columns."""
    r, c = np.meshgrid(np.arange(rows - 1), np.arange(columns), indexing="ij")
    here = r * columns + c
    right = r * columns + (c + 1) % columns
    faces = np.concatenate(
        [
            np.stack([here, right, here + columns], axis=-1).reshape(-1, 3),
            np.stack([right, right + columns, here + columns], axis=-1).reshape(-1, 3),
        ]
    )
    return faces.astype(np.uint32)


def superellipsoid_mesh(
    semi_axes: npt.ArrayLike, roundness: float = 1.0, *, rings: int = 16, segments: int = 32
) -> MeshArrays:
    """A superellipsoid centred on the origin: a sphere at ``roundness`` 1, a box with
    rounded edges towards 0 (the cross-section in ``x-y`` is what is squared off).

    Args:
        semi_axes: ``(3,)`` half extents along ``x``, ``y``, ``z``, metres.
        roundness: the horizontal exponent, in (0, 1]; the vertical one is its square root.
        rings, segments: vertex rows (pole to pole) and columns (around ``z``).
    """
    a = np.asarray(semi_axes, dtype=np.float64)
    eta = np.linspace(-0.5 * np.pi, 0.5 * np.pi, rings + 1)[:, None]
    omega = np.linspace(-np.pi, np.pi, segments, endpoint=False)[None, :]
    vertical = np.sqrt(roundness)
    ring = _signed_power(np.cos(eta), vertical)
    vertices = np.stack(
        np.broadcast_arrays(
            a[0] * ring * _signed_power(np.cos(omega), roundness),
            a[1] * ring * _signed_power(np.sin(omega), roundness),
            a[2] * _signed_power(np.sin(eta), vertical),
        ),
        axis=-1,
    ).reshape(-1, 3)
    # Rows run from the -z pole upwards and columns counter-clockwise seen from +z, so
    # (here, right, above) turns counter-clockwise seen from outside.
    return vertices.astype(np.float32), _grid_faces(rings + 1, segments)


def tapered_tube_mesh(end_radius: float, *, segments: int = 24) -> MeshArrays:
    """An open tube along ``x`` from -0.5 to 0.5, radius 1 at -0.5 and ``end_radius`` at 0.5.

    Scaled by (length, r, r) it is one phalanx between its joints; the spheres at the
    joints close its ends.
    """
    omega = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)[None, :]
    radius = np.array([[1.0], [end_radius]])
    vertices = np.stack(
        np.broadcast_arrays(
            np.array([[-0.5], [0.5]]), radius * np.cos(omega), radius * np.sin(omega)
        ),
        axis=-1,
    ).reshape(-1, 3)
    return vertices.astype(np.float32), _grid_faces(2, segments)


_SKIN_RGB = (226, 184, 150)
_GHOST_RGB = (70, 150, 255)


def _linear_rgb(srgb: tuple[int, int, int]) -> tuple[int, int, int]:
    """The colour as viser's client needs it for a batched mesh, 0-255.

    Its batched meshes take the bytes as linear RGB (``THREE.Color(r / 255, ...)``)
    while its plain meshes take sRGB, so the same skin tone would come out washed
    out on the fingers beside the palm; this is the sRGB transfer function undone.
    """
    c = np.asarray(srgb, dtype=np.float64) / 255.0
    linear = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    r, g, b = (int(v) for v in np.round(255.0 * linear))
    return r, g, b


GHOST_OPACITY = 0.3
"""Opacity of the translucent hand that shows the desired pose."""


class HandScene:
    """One viser server showing a glove station's hand: measured pose and a ghost.

    The measured hand (palm, 15 phalanges, 20 joints and tips) is opaque and skin-toned;
    the desired pose is a translucent ghost of the fingers (:data:`GHOST_OPACITY`). A
    hand's phalanges are one batched mesh and its joints another, so an update is two
    messages per hand; the palm never moves. Nothing of viser's own interface is meant
    for a therapist: ``backend.hand_proxy`` hides it in the page it serves. The server
    has no authentication: bind it to a loopback address and reach it through
    ``backend.hand_proxy``.

    Thread-safe: ``show`` may run on a display-rate thread while ``set_hand`` runs on
    a request's thread.
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 8090,
        *,
        finger_lengths_mm: npt.ArrayLike = DEFAULT_FINGER_LENGTHS_MM,
        side: Side = "right",
        label: str | None = None,
    ) -> None:
        """Start the server and draw a hand at rest (all angles 0 rad).

        Args:
            host: address to bind; keep it loopback (no authentication).
            port: port to ask for; viser takes the next free one if it is taken,
                and ``0`` lets the system choose. Read the real one from :attr:`port`.
            finger_lengths_mm: ``(5,)`` mm, see :func:`hand_geometry`.
            side: ``"right"`` or ``"left"``.
            label: title shown in the client's panel.
        """
        geometry = hand_geometry(finger_lengths_mm)
        self._side: Side = _validated_side(side)  # both checked before a server starts
        self._geometry = geometry
        self._host = host
        self._lock = threading.Lock()
        # Coarse meshes: drawn in software (no GPU) every triangle costs, and at the
        # panel's size 12 facets around a finger already read as round.
        self._tube = tapered_tube_mesh(SEGMENT_TAPER, segments=12)
        self._sphere = superellipsoid_mesh(np.ones(3), rings=6, segments=12)
        self._measured_rad = np.zeros(N_FINGERS)
        self._desired_rad = np.zeros(N_FINGERS)
        self._ghost_visible = True
        self._shown: tuple[FloatArray, FloatArray, bool] = (
            self._measured_rad,
            self._desired_rad,
            self._ghost_visible,
        )
        """The pose the scene shows (measured, desired, ghost visible)."""
        self._stopped = False
        self._measured: _HandNodes | None = None
        self._ghost: _HandNodes | None = None
        self._server = viser.ViserServer(host=host, port=port, label=label, verbose=False)
        try:
            # Not control_layout="collapsible": viser 1.1 deprecates it (a warning). The
            # control panel starts minimised; the proxy's page hides it altogether.
            self._server.gui.configure_theme(show_logo=False, show_share_button=False)
            self._server.gui.main_panel.minimize()
            # From the little-finger side, above the hand: the fingers' curl shows in
            # profile, and palm and fingers fill the panel.
            middle_m = float(geometry.phalanx_lengths_m[2].sum())
            self._server.initial_camera.position = (
                -0.1 * middle_m,
                -1.7 * middle_m,
                0.75 * middle_m,
            )
            self._server.initial_camera.look_at = (0.55 * middle_m, 0.0, -0.25 * middle_m)
            with self._lock:
                self._build()
            self._server.on_client_connect(self._bring_up_to_date)
        except BaseException:
            self._server.stop()
            raise

    @property
    def port(self) -> int:
        """The port the server listens on (may differ from the one asked for)."""
        return self._server.get_port()

    @property
    def host(self) -> str:
        """The address the server is bound to."""
        return self._host

    @property
    def server(self) -> viser.ViserServer:
        """The viser server, for adding GUI or scene elements beside the hand.

        Leave ``/hand`` alone: this object owns it.
        """
        return self._server

    @property
    def viewer_count(self) -> int:
        """Number of browsers connected now.

        viser counts a browser once it has reported its camera, which its client
        does as soon as it has connected.
        """
        return len(self._server.get_clients())

    @property
    def side(self) -> Side:
        """The hand drawn: ``"left"`` or ``"right"``."""
        return self._side

    @property
    def geometry(self) -> HandGeometry:
        """The drawn hand's dimensions (right-hand frame), metres."""
        return self._geometry

    @property
    def measured_rad(self) -> FloatArray:
        """``(5,)`` bending angles the measured hand shows now, rad (a copy)."""
        with self._lock:
            return self._measured_rad.copy()

    @property
    def desired_rad(self) -> FloatArray:
        """``(5,)`` bending angles the ghost hand shows now, rad (a copy)."""
        with self._lock:
            return self._desired_rad.copy()

    def set_hand(self, finger_lengths_mm: npt.ArrayLike, side: Side) -> None:
        """Rebuild both hands for another patient; the angles shown are kept.

        Args:
            finger_lengths_mm: ``(5,)`` mm, see :func:`hand_geometry`.
            side: ``"right"`` or ``"left"``.

        Raises:
            ParameterError: for implausible lengths or an unknown side; the hand
                shown is left as it was.
        """
        geometry = hand_geometry(finger_lengths_mm)
        checked_side = _validated_side(side)
        with self._lock:
            self._geometry = geometry
            self._side = checked_side
            self._build()

    def show(self, measured_rad: npt.ArrayLike, desired_rad: npt.ArrayLike | None) -> None:
        """Show the measured and the desired bending angles; call at display rate.

        Args:
            measured_rad: ``(5,)`` rad, positive flexes. A NaN (no reading) holds that
                finger's previous pose.
            desired_rad: ``(5,)`` rad for the ghost hand, NaN holds likewise; ``None``
                hides the ghost (no trajectory running).

        Raises:
            ParameterError: if an array is not of shape ``(5,)``.
        """
        measured = _angles("measured_rad", measured_rad)
        desired = None if desired_rad is None else _angles("desired_rad", desired_rad)
        with self._lock:
            if self._stopped:
                return
            self._measured_rad = np.where(np.isfinite(measured), measured, self._measured_rad)
            if desired is not None:
                self._desired_rad = np.where(np.isfinite(desired), desired, self._desired_rad)
            self._ghost_visible = desired is not None
            # Nobody watching: the scene can wait (the pose above is kept), which spares the
            # server the hand's kinematics and viser's messages at display rate. A browser
            # that connects is brought up to date (``_bring_up_to_date``).
            if self._server.get_clients():
                self._push()

    def _bring_up_to_date(self, _client: viser.ClientHandle) -> None:
        """A browser has connected: it is shown the pose kept while nobody watched, not the
        one sent when the last browser was there (viser's thread pool)."""
        with self._lock:
            if not self._stopped:
                self._push()

    def _push(self) -> None:
        """Bring the scene to the pose kept, sending only what changed; lock held."""
        assert self._measured is not None and self._ghost is not None
        shown_measured, shown_desired, shown_visible = self._shown
        update_measured = not np.array_equal(self._measured_rad, shown_measured)
        update_ghost = not np.array_equal(self._desired_rad, shown_desired)
        if not (update_measured or update_ghost or self._ghost_visible != shown_visible):
            return
        with self._server.atomic():
            if update_measured:
                self._measured.move_to(self._instances(self._measured_rad))
            if update_ghost:
                self._ghost.move_to(self._instances(self._desired_rad))
            if self._ghost_visible != shown_visible:
                self._ghost.set_visible(self._ghost_visible)
        self._shown = (self._measured_rad, self._desired_rad, self._ghost_visible)

    def stop(self) -> None:
        """Stop the server and its thread. Idempotent; ``show`` does nothing afterwards."""
        with self._lock:
            if self._stopped:
                return
            self._stopped = True
        self._server.stop()

    def _instances(self, bend_rad: FloatArray) -> _Instances:
        """Poses of the batched instances: the 15 phalanges, then the 20 joints and tips."""
        pose = _segment_poses(bend_rad, self._geometry, self._side)
        joints = np.concatenate(
            [pose.joint_positions_m, pose.fingertip_positions_m[:, None, :]], axis=1
        )
        return _Instances(
            pose.segment_positions_m.reshape(-1, 3).astype(np.float32),
            pose.segment_wxyzs.reshape(-1, 4).astype(np.float32),
            joints.reshape(-1, 3).astype(np.float32),
        )

    def _build(self) -> None:
        """(Re)create both hands for the current geometry and side; lock held."""
        geometry = self._geometry
        radii = geometry.joint_radii_m
        tube_scales = np.stack(
            [geometry.phalanx_lengths_m, radii[:, :-1], radii[:, :-1]], axis=-1
        ).reshape(-1, 3)
        sphere_scales = radii.reshape(-1)  # uniform
        scales = (tube_scales.astype(np.float32), sphere_scales.astype(np.float32))
        # Adding a node under an existing name replaces it (viser supports this
        # explicitly), so clients never see a moment without a hand.
        with self._server.atomic():
            palm_vertices, palm_faces = superellipsoid_mesh(
                0.5 * geometry.palm_size_m, _PALM_ROUNDNESS, rings=10, segments=24
            )
            self._server.scene.add_mesh_simple(
                "/hand/palm",
                vertices=palm_vertices,
                faces=palm_faces,
                color=_SKIN_RGB,
                flat_shading=False,
                cast_shadow=False,
            )
            self._measured = self._add_hand(
                "/hand/measured",
                self._instances(self._measured_rad),
                scales,
                color=_linear_rgb(_SKIN_RGB),
                opacity=None,
                visible=True,
            )
            self._ghost = self._add_hand(
                "/hand/desired",
                self._instances(self._desired_rad),
                scales,
                color=_linear_rgb(_GHOST_RGB),
                opacity=GHOST_OPACITY,
                visible=self._ghost_visible,
            )
        self._shown = (self._measured_rad, self._desired_rad, self._ghost_visible)

    def _add_hand(
        self,
        name: str,
        instances: _Instances,
        scales: tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]],
        *,
        color: tuple[int, int, int],
        opacity: float | None,
        visible: bool,
    ) -> _HandNodes:
        """One hand's fingers: a batched mesh of phalanges and one of joints."""
        add = self._server.scene.add_batched_meshes_simple
        meshes = []
        for part, (vertices, faces), wxyzs, positions, part_scales in (
            ("phalanges", self._tube, instances.phalanx_wxyzs, instances.phalanx_positions,
             scales[0]),
            ("joints", self._sphere, _IDENTITY_WXYZS, instances.joint_positions, scales[1]),
        ):  # fmt: skip
            meshes.append(
                add(
                    f"{name}/{part}",
                    vertices=vertices,
                    faces=faces,
                    batched_wxyzs=wxyzs,
                    batched_positions=positions,
                    batched_scales=part_scales,
                    batched_colors=color,
                    opacity=opacity,
                    cast_shadow=False,  # a shadow map would draw every triangle twice
                    lod="off",
                    visible=visible,
                )
            )
        phalanges, joints = meshes
        return _HandNodes(phalanges, joints)


_PALM_ROUNDNESS = 0.35
# Every joint sphere keeps the hand frame's orientation (a sphere has none of its own).
_IDENTITY_WXYZS = np.tile(np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32), (20, 1))


@dataclass(frozen=True)
class _Instances:
    """Where one hand's batched instances are: ``(15, 3)``, ``(15, 4)``, ``(20, 3)``."""

    phalanx_positions: npt.NDArray[np.float32]
    phalanx_wxyzs: npt.NDArray[np.float32]
    joint_positions: npt.NDArray[np.float32]


@dataclass(frozen=True)
class _HandNodes:
    """The two batched meshes of one hand's fingers."""

    phalanges: viser.BatchedMeshHandle
    joints: viser.BatchedMeshHandle

    def move_to(self, instances: _Instances) -> None:
        self.phalanges.batched_positions = instances.phalanx_positions
        self.phalanges.batched_wxyzs = instances.phalanx_wxyzs
        self.joints.batched_positions = instances.joint_positions

    def set_visible(self, visible: bool) -> None:
        self.phalanges.visible = visible
        self.joints.visible = visible


def _angles(field: str, values: npt.ArrayLike) -> FloatArray:
    angles = np.asarray(values, dtype=np.float64)
    if angles.shape != (N_FINGERS,):
        raise ParameterError(field, f"must have shape ({N_FINGERS},), got {angles.shape}")
    return angles


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class HandViews:
    """One :class:`HandScene` per glove station, created on first use, loopback only.

    Station ``n`` asks for port ``base_port + n`` (viser moves on to the next free
    port if it is taken; ``base_port=0`` lets the system choose every port). The
    servers have no authentication, so only loopback hosts are accepted and browsers
    reach them through ``backend.hand_proxy``.
    """

    def __init__(self, host: str = "127.0.0.1", base_port: int = 8090) -> None:
        """Args:
            host: loopback address to bind every scene to.
            base_port: port of station 0; ``0`` for system-chosen ports.

        Raises:
            ParameterError: for a host that is not loopback or a port outside 0-65535.
        """
        if not _is_loopback(host):
            raise ParameterError(
                "host",
                f"must be a loopback address (the 3D view has no authentication), got {host!r}",
            )
        if not 0 <= base_port <= 65535:
            raise ParameterError("base_port", f"must be in [0, 65535], got {base_port}")
        self._host = host
        self._base_port = base_port
        self._scenes: dict[int, HandScene] = {}
        self._lock = threading.Lock()

    @property
    def host(self) -> str:
        """The loopback address every scene is bound to."""
        return self._host

    def scene(self, station_id: int) -> HandScene:
        """The scene of ``station_id``, started now if it has none yet.

        Raises:
            ParameterError: for a negative station id.
        """
        if station_id < 0:
            raise ParameterError("station_id", f"must be >= 0, got {station_id}")
        with self._lock:
            scene = self._scenes.get(station_id)
            if scene is None:
                port = self._base_port + station_id if self._base_port else 0
                scene = HandScene(self._host, port, label=f"Station {station_id}")
                self._scenes[station_id] = scene
            return scene

    def get(self, station_id: int) -> HandScene | None:
        """The scene of ``station_id`` if it has been started, else ``None`` (never starts one)."""
        with self._lock:
            return self._scenes.get(station_id)

    def ports(self) -> dict[int, int]:
        """Port of every started scene, by station id."""
        with self._lock:
            return {station: scene.port for station, scene in self._scenes.items()}

    def stop_all(self) -> None:
        """Stop every scene; a later :meth:`scene` starts a fresh one."""
        with self._lock:
            scenes = list(self._scenes.values())
            self._scenes.clear()
        for scene in scenes:
            scene.stop()
