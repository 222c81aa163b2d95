"""Centre of mass and inertia of a waste object from its mesh, scaled to a given mass.

Solid objects (wood, foam, shoes) use the uniform-density solid of the mesh. Closed thin-walled objects
(bottles, cans, boxes: the mass sits in the skin) use a shell: the solid minus a copy of itself shrunk
about the centre of mass by `shell_inner_scale`; per unit mass that multiplies the solid inertia by
(1 - s^5) / (1 - s^3) (5/3 for an infinitely thin skin) and keeps the centre of mass. Open objects (cups)
are meshed with their real walls, so their solid already is the shell.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from cell.waste.errors import ShapeError
from cell.waste.rotations import matrix_to_quat

_MIN_PRINCIPAL_KGM2 = 1e-9


@dataclass(frozen=True, eq=False)
class MassProperties:
    """Mass (kg), centre of mass (m, mesh frame) and 3x3 inertia about it (kg m^2, mesh axes)."""

    mass_kg: float
    com_m: np.ndarray
    inertia_full_kgm2: np.ndarray


def mesh_mass_properties(
    mesh: trimesh.Trimesh, mass_kg: float, *, shell_inner_scale: float | None = None
) -> MassProperties:
    """Mass properties of `mesh` (watertight, metres) with total mass `mass_kg`."""
    if mass_kg <= 0:
        raise ShapeError(f"mass must be positive, got {mass_kg} kg")
    volume = float(mesh.volume)
    if not np.isfinite(volume) or volume <= 1e-12:
        raise ShapeError(f"mesh volume {volume:.3g} m^3 is not a positive volume (is the mesh closed?)")
    density = mass_kg / volume
    inertia = np.asarray(mesh.moment_inertia, dtype=float) * density  # trimesh: density 1, about the COM
    if shell_inner_scale is not None:
        s = float(shell_inner_scale)
        if not 0.0 < s < 1.0:
            raise ShapeError("shell_inner_scale must be in (0, 1)")
        inertia = inertia * (1 - s**5) / (1 - s**3)
    inertia = 0.5 * (inertia + inertia.T)
    return MassProperties(float(mass_kg), np.asarray(mesh.center_mass, dtype=float), inertia)


def principal_inertia(inertia_full_kgm2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(principal moments (3,) kg m^2, quat_wxyz of the principal axes in the object frame).

    Moments are floored at 1e-9 kg m^2 and made to satisfy the triangle inequality MuJoCo checks.
    """
    vals, vecs = np.linalg.eigh(np.asarray(inertia_full_kgm2, dtype=float))
    if np.linalg.det(vecs) < 0:
        vecs[:, 2] *= -1
    vals = np.maximum(vals, _MIN_PRINCIPAL_KGM2)
    for i in range(3):  # A + B >= C for every permutation
        others = vals.sum() - vals[i]
        vals[i] = min(vals[i], others)
    return vals, matrix_to_quat(vecs)
