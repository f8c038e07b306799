"""The 3D hand drawn by one viser server per glove station.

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

import threading
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import viser

from backend.hand import guard
from backend.hand.kinematics import (
    DEFAULT_FINGER_LENGTHS_MM,
    SEGMENT_TAPER,
    FloatArray,
    HandGeometry,
    Side,
    hand_geometry,
    segment_poses,
    validated_side,
)
from backend.hand.meshes import superellipsoid_mesh, tapered_tube_mesh
from pamcore.exceptions import ParameterError
from pamcore.parameters import N_FINGERS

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
    for a therapist: ``backend.hand.proxy`` hides it in the page it serves. The server
    has no authentication: bind it to a loopback address and reach it through
    ``backend.hand.proxy``.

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
        self._side: Side = validated_side(side)  # both checked before a server starts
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
        guard.install()  # only the API's proxy may connect (backend.hand.guard)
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
        checked_side = validated_side(side)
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
        pose = segment_poses(bend_rad, self._geometry, self._side)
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
            (
                "phalanges",
                self._tube,
                instances.phalanx_wxyzs,
                instances.phalanx_positions,
                scales[0],
            ),
            ("joints", self._sphere, _IDENTITY_WXYZS, instances.joint_positions, scales[1]),
        ):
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
