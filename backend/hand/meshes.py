"""Meshes of the 3D hand, built in numpy (a few dozen lines, no mesh library): a
superellipsoid for the palm and the joints, a tapered tube for a phalanx."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from backend.hand.kinematics import FloatArray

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
