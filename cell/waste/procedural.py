"""Procedural waste objects: `make_waste_object(category, rng)` for each of the 13 categories.

Deterministic: the object depends only on the state of `rng` (same state -> identical mesh, texture
and properties). Typical cost 1-15 ms per object.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import trimesh

from cell.waste.categories import CategoryProperties, category_properties
from cell.waste.mass_properties import mesh_mass_properties
from cell.waste.shape_build import ShapeBuild, uniform
from cell.waste.shapes.bottles import build_bottle
from cell.waste.shapes.boxes import build_paper_box
from cell.waste.shapes.cans import build_can
from cell.waste.shapes.containers import build_container
from cell.waste.shapes.cups import build_mug, build_open_cup
from cell.waste.shapes.foam import build_foam
from cell.waste.shapes.shoe import build_shoe
from cell.waste.shapes.tape import build_tape
from cell.waste.shapes.toy import build_toy
from cell.waste.shapes.wood import build_wood
from cell.waste.stable_poses import stable_rest_quats
from cell.waste.waste_object import WasteObject

Builder = Callable[[np.random.Generator, CategoryProperties], ShapeBuild]

BUILDERS: dict[str, Builder] = {
    "plastic_bottle": lambda rng, p: build_bottle(rng, p, glass=False),
    "plastic_container": build_container,
    "paper_box": build_paper_box,
    "paper_cup": lambda rng, p: build_open_cup(rng, p, glass=False),
    "metal_can": build_can,
    "glass_bottle": lambda rng, p: build_bottle(rng, p, glass=True),
    "glass_cup": lambda rng, p: build_open_cup(rng, p, glass=True),
    "ceramic_cup": build_mug,
    "wood": build_wood,
    "foam": build_foam,
    "tape": build_tape,
    "shoe": build_shoe,
    "toy": build_toy,
}

TORSIONAL_FRICTION_M = 0.005
ROLLING_FRICTION_M = 0.0001


def make_waste_object(category: str, rng: np.random.Generator) -> WasteObject:
    """A random object of `category` (one of `CATEGORIES`); raises `UnknownCategoryError` otherwise.

    Sizes, mass and friction are drawn within the category's `CategoryProperties` ranges. The object
    frame has its origin at the centre of mass; rest orientations are listed most likely first.
    """
    props = category_properties(category)
    build = BUILDERS[category](rng, props)
    mass_kg = _mass_kg(build, props, rng)
    friction = (uniform(rng, props.sliding_friction_range), TORSIONAL_FRICTION_M, ROLLING_FRICTION_M)
    return assemble(build, category=category, mass_kg=mass_kg, friction=friction)


def assemble(
    build: ShapeBuild, *, category: str, mass_kg: float, friction: tuple[float, float, float],
    source: str = "procedural",
) -> WasteObject:
    """Turn a build-frame `ShapeBuild` into a `WasteObject` (COM at the origin, rest poses filled in)."""
    mesh = trimesh.Trimesh(vertices=build.vertices_m, faces=build.faces, process=False)
    mp = mesh_mass_properties(mesh, mass_kg, shell_inner_scale=build.shell_inner_scale)
    com = mp.com_m
    visual = trimesh.Trimesh(vertices=build.vertices_m - com, faces=build.faces, process=False)
    parts = tuple(p.translated(-com) for p in build.collision_parts)
    quats, names = build.rest_quats_wxyz, build.rest_pose_names
    if not quats:
        points = np.vstack([p.hull_points_m() for p in parts])
        found = stable_rest_quats(points)
        quats = tuple(q for q, _ in found)
        names = tuple("stable" for _ in found)
    return WasteObject(
        category=category,
        name_hint=build.name_hint,
        visual_mesh=visual,
        texture_rgb=build.texture_rgb,
        texcoords_uv=build.texcoords_uv,
        face_texcoords=build.face_texcoords,
        rgba=build.rgba,
        collision_parts=parts,
        mass_kg=float(mass_kg),
        inertia_full_kgm2=mp.inertia_full_kgm2,
        friction=friction,
        rest_quats_wxyz=tuple(np.asarray(q, dtype=float) for q in quats),
        rest_pose_names=tuple(names),
        source=source,
    )


def _mass_kg(build: ShapeBuild, props: CategoryProperties, rng: np.random.Generator) -> float:
    """Mass in the category range: from the build's density estimate, or bigger objects heavier."""
    lo, hi = props.mass_range_kg
    u = float(rng.uniform(0.0, 1.0))
    if build.mass_hint_kg is not None:
        return float(np.clip(build.mass_hint_kg, lo, hi))
    return lo + (hi - lo) * float(np.clip(0.6 * build.size_fraction + 0.4 * u, 0.0, 1.0))
