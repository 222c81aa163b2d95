"""User object catalogs: meshes on disk described by ``catalog.json``.

    {"objects": [{"mesh": "a.stl", "category": "metal_can", "scale": 1.0, "mass": 0.03}]}

- mesh: a file trimesh reads (OBJ, STL, PLY, GLB, ...), relative to the catalog directory.
- category: one of the 13 `CATEGORIES` or "other".
- scale (optional, default 1.0): factor that turns mesh units into metres (0.001 for millimetres).
- mass (optional, kg): default the category's typical mass, or 300 kg/m^3 times the volume for "other".

The mesh is recentred at its centre of mass (of the solid when it is watertight, else of its hull).
Collision: the convex hull of the mesh, one convex_mesh part. A concave user mesh (a cup, a bowl) thus
collides as a solid: decompose it offline (e.g. CoACD) into convex pieces if that matters. Rest poses
are the most stable facets of the hull (`stable_poses`), at most three.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import trimesh

from cell.waste.categories import OTHER_CATEGORY, category_properties, validate_category
from cell.waste.collision_shapes import hull_part
from cell.waste.errors import CatalogError, ShapeError, UnknownCategoryError
from cell.waste.procedural import ROLLING_FRICTION_M, TORSIONAL_FRICTION_M, assemble
from cell.waste.shape_build import ShapeBuild
from cell.waste.waste_object import WasteObject

CATALOG_FILE = "catalog.json"
OTHER_DENSITY_KG_M3 = 300.0
OTHER_SLIDING_FRICTION = 0.5
DEFAULT_RGBA = (0.6, 0.6, 0.6, 1.0)


def load_catalog(objects_dir: str | Path) -> list[WasteObject]:
    """Load every object listed in ``objects_dir/catalog.json`` (raises `CatalogError`)."""
    root = Path(objects_dir)
    path = root / CATALOG_FILE
    if not path.is_file():
        raise CatalogError(f"no catalog: {path} does not exist (expected {CATALOG_FILE} in {root})")
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise CatalogError(f"{path}: malformed JSON at line {exc.lineno} column {exc.colno}: {exc.msg}") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("objects"), list):
        raise CatalogError(f'{path}: expected an object with an "objects" list, e.g. {{"objects": [...]}}')
    return [_load_entry(root, path, i, entry) for i, entry in enumerate(doc["objects"])]


def _load_entry(root: Path, catalog: Path, index: int, entry: object) -> WasteObject:
    where = f"{catalog}: objects[{index}]"
    if not isinstance(entry, dict):
        raise CatalogError(f"{where} must be an object like {{\"mesh\": ..., \"category\": ...}}, got {entry!r}")
    if "mesh" not in entry or not isinstance(entry["mesh"], str):
        raise CatalogError(f'{where} has no "mesh" file name')
    where = f'{where} (mesh "{entry["mesh"]}")'
    category = entry.get("category", OTHER_CATEGORY)
    try:
        validate_category(str(category), allow_other=True)
    except UnknownCategoryError as exc:
        raise CatalogError(f"{where}: {exc}") from exc
    scale = _positive(entry, "scale", 1.0, where)
    mass = _positive(entry, "mass", None, where)
    mesh_path = root / entry["mesh"]
    if not mesh_path.is_file():
        raise CatalogError(f"{where}: mesh file {mesh_path} does not exist")
    try:
        mesh = trimesh.load(mesh_path, force="mesh")
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise CatalogError(f"{where}: trimesh cannot read {mesh_path}: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0 or len(mesh.vertices) < 4:
        raise CatalogError(f"{where}: {mesh_path} contains no triangles")
    try:
        return _to_waste_object(mesh, category, scale, mass, str(mesh_path))
    except ShapeError as exc:
        raise CatalogError(f"{where}: {exc}") from exc


def _positive(entry: dict, key: str, default: float | None, where: str) -> float | None:
    if key not in entry:
        return default
    value = entry[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
        raise CatalogError(f'{where}: "{key}" must be a positive number, got {value!r}')
    return float(value)


def _to_waste_object(
    mesh: trimesh.Trimesh, category: str, scale: float, mass: float | None, source: str
) -> WasteObject:
    vertices = np.asarray(mesh.vertices, dtype=float) * scale
    faces = np.asarray(mesh.faces, dtype=np.int64)
    geometry = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    hull = geometry.convex_hull
    if hull.volume <= 1e-12:
        raise ShapeError("mesh is flat or empty (its convex hull has no volume)")
    # mass properties from the mesh when it is a closed volume, else from its hull
    solid = geometry if geometry.is_volume else hull
    if category == OTHER_CATEGORY:
        mass = OTHER_DENSITY_KG_M3 * float(solid.volume) if mass is None else mass
        sliding = OTHER_SLIDING_FRICTION
    else:
        props = category_properties(category)
        mass = props.typical_mass_kg if mass is None else mass
        sliding = props.typical_sliding_friction
    build = ShapeBuild(
        name_hint=Path(source).stem,
        vertices_m=np.asarray(solid.vertices, dtype=float),
        faces=np.asarray(solid.faces, dtype=np.int64),
        texcoords_uv=None,
        face_texcoords=None,
        texture_rgb=None,
        rgba=_rgba_of(mesh),
        collision_parts=(hull_part(np.asarray(hull.vertices)),),
        rest_quats_wxyz=(),
        rest_pose_names=(),
        size_fraction=0.5,
    )
    obj = assemble(build, category=category, mass_kg=mass,
                   friction=(sliding, TORSIONAL_FRICTION_M, ROLLING_FRICTION_M), source=source)
    changes: dict = {}
    if solid is not geometry:  # show the user's mesh, not its hull, moved like the hull
        com = np.asarray(solid.center_mass)
        changes["visual_mesh"] = trimesh.Trimesh(vertices=vertices - com, faces=faces, process=False)
    texture, texcoords = _texture_of(mesh)
    if texture is not None:
        changes.update(texture_rgb=texture, texcoords_uv=texcoords, face_texcoords=faces.copy())
    return dataclasses.replace(obj, **changes) if changes else obj


def _texture_of(mesh: trimesh.Trimesh) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The mesh's own texture image and per-vertex UVs if it has them (else None, None)."""
    visual = mesh.visual
    if isinstance(visual, trimesh.visual.TextureVisuals) and visual.uv is not None:
        material = visual.material
        image = getattr(material, "baseColorTexture", None) or getattr(material, "image", None)
        if image is not None and len(visual.uv) == len(mesh.vertices):
            return np.asarray(image.convert("RGB"), dtype=np.uint8), np.asarray(visual.uv, dtype=float)
    return None, None


def _rgba_of(mesh: trimesh.Trimesh) -> tuple[float, float, float, float]:
    """Main colour of the mesh (0..1), or grey."""
    try:
        colour = np.asarray(mesh.visual.main_color, dtype=float) / 255.0
        return tuple(float(c) for c in colour[:4])
    except Exception:
        return DEFAULT_RGBA
