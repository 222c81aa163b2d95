"""Physical facts about the procedural waste objects and user catalogs (cell.waste).

Scenes here mimic the cell: a static belt box (top at z = 0, friction 0.6) with the cell's solver options
(sleeping off, so resting is the physics and not the sleep heuristic).
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from cell.physics import STATIC_CONAFFINITY, STATIC_CONTYPE, apply_physics_options
from cell.waste import (
    CATEGORIES,
    PICK_TARGET_CATEGORIES,
    PICK_TARGET_MAX_WIDTH_M,
    CatalogError,
    UnknownCategoryError,
    WasteObject,
    add_waste_body,
    category_properties,
    load_catalog,
    make_waste_object,
    spawn_height_m,
)
from cell.waste.mujoco_body import OBJECT_SOLREF
from cell.waste.rotations import quat_multiply, quat_to_matrix, yaw_quat

BELT_FRICTION = (0.6, 0.005, 0.0001)
SPACING_M = 0.4  # larger than any object, so objects never touch each other
OBJECTS_PER_SCENE = 10
SCENES_PER_CATEGORY = 5


# ----------------------------------------------------------------------------- helpers
def _belt_spec(half_x_m: float, half_y_m: float) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    apply_physics_options(spec, sleep=False)
    spec.worldbody.add_geom(
        name="belt", type=mujoco.mjtGeom.mjGEOM_BOX, size=[half_x_m, half_y_m, 0.02], pos=[0, 0, -0.02],
        friction=list(BELT_FRICTION), contype=STATIC_CONTYPE, conaffinity=STATIC_CONAFFINITY,
    )
    return spec


def _spawn_scene(objs: list[WasteObject], rng: np.random.Generator) -> tuple[mujoco.MjModel, list[str]]:
    """Objects on a grid, each in a random rest pose with a random yaw, 2-5 mm above the belt."""
    cols = 5
    rows = (len(objs) + cols - 1) // cols
    spec = _belt_spec(cols * SPACING_M / 2 + 0.2, rows * SPACING_M / 2 + 0.2)
    poses = []
    for i, obj in enumerate(objs):
        k = int(rng.integers(len(obj.rest_quats_wxyz)))
        quat = quat_multiply(yaw_quat(rng.uniform(0, 2 * np.pi)), obj.rest_quats_wxyz[k])
        x = (i % cols - (cols - 1) / 2) * SPACING_M
        y = (i // cols - (rows - 1) / 2) * SPACING_M
        z = spawn_height_m(obj, quat, rng.uniform(0.002, 0.005))
        add_waste_body(spec, obj, name=f"obj{i}", pos_m=(x, y, z), quat_wxyz=quat)
        poses.append(f"{obj.name_hint}/{obj.rest_pose_names[k]}")
    return spec.compile(), poses


def _min_width_of_points(points_xy: np.ndarray) -> float:
    """Smallest width of a 2D point set across any direction (1/4 degree grid)."""
    a = np.deg2rad(np.arange(0.0, 180.0, 0.25))
    proj = points_xy @ np.stack([np.cos(a), np.sin(a)])
    return float((proj.max(axis=0) - proj.min(axis=0)).min())


def _fingerprint(obj: WasteObject) -> str:
    h = hashlib.sha256()
    for arr in (obj.visual_mesh.vertices, obj.visual_mesh.faces, obj.inertia_full_kgm2):
        h.update(np.ascontiguousarray(arr).tobytes())
    if obj.texture_rgb is not None:
        h.update(obj.texture_rgb.tobytes())
    for p in obj.collision_parts:
        h.update(p.kind.encode() + np.asarray(p.size).tobytes() + p.pos_m.tobytes() + p.quat_wxyz.tobytes())
    h.update(np.array([obj.mass_kg, *obj.friction]).tobytes())
    return h.hexdigest()


# ----------------------------------------------------------------------------- physics on the belt
@pytest.mark.slow
@pytest.mark.parametrize("category", CATEGORIES)
def test_objects_dropped_in_rest_poses_settle_within_1s_without_penetration_or_drift(category: str) -> None:
    """50 objects per category dropped 2-5 mm in their rest poses: at t = 1 s every object moves under
    5 mm/s and 0.05 rad/s; from 1 s to 2 s it moves under 1 mm and no contact penetrates 2 mm."""
    seed0 = 1000 * CATEGORIES.index(category)
    for scene in range(SCENES_PER_CATEGORY):
        rng = np.random.default_rng(seed0 + scene)
        objs = [make_waste_object(category, rng) for _ in range(OBJECTS_PER_SCENE)]
        model, poses = _spawn_scene(objs, rng)
        data = mujoco.MjData(model)
        steps_per_s = int(round(1.0 / model.opt.timestep))
        for _ in range(steps_per_s):
            mujoco.mj_step(model, data)
        qvel = data.qvel.reshape(-1, 6)
        speed_mps = np.linalg.norm(qvel[:, :3], axis=1)
        spin_radps = np.linalg.norm(qvel[:, 3:], axis=1)
        pos_1s = data.qpos.reshape(-1, 7)[:, :3].copy()
        max_pen_m = 0.0
        for _ in range(steps_per_s):
            mujoco.mj_step(model, data)
            if data.ncon:
                max_pen_m = max(max_pen_m, float(-data.contact.dist[: data.ncon].min()))
        pos_2s = data.qpos.reshape(-1, 7)[:, :3]
        drift_m = np.linalg.norm(pos_2s - pos_1s, axis=1)

        where = f"{category} scene {scene}"
        assert np.all(np.isfinite(data.qpos)), f"{where}: NaN in qpos"
        assert np.all(pos_2s[:, 2] > 0.0), f"{where}: an object fell through the belt"
        for i, pose in enumerate(poses):
            assert speed_mps[i] < 0.005, f"{where} {pose}: {speed_mps[i] * 1e3:.1f} mm/s at t = 1 s"
            assert spin_radps[i] < 0.05, f"{where} {pose}: {spin_radps[i]:.3f} rad/s at t = 1 s"
            assert drift_m[i] < 0.001, f"{where} {pose}: drifted {drift_m[i] * 1e3:.2f} mm in 1 s"
        assert max_pen_m < 0.002, f"{where}: penetration {max_pen_m * 1e3:.2f} mm"


def test_pick_targets_fit_an_85mm_gripper_in_every_rest_pose() -> None:
    """Every pick-target object (50 seeds per category) is at most 80 mm wide across some horizontal axis
    in every rest pose, for its collision geometry and for its visual mesh."""
    for category in PICK_TARGET_CATEGORIES:
        for seed in range(50):
            obj = make_waste_object(category, np.random.default_rng(seed))
            for quat, pose in zip(obj.rest_quats_wxyz, obj.rest_pose_names):
                w_col = obj.min_horizontal_width_m(quat)
                xy = obj.visual_mesh.vertices @ quat_to_matrix(quat).T
                w_vis = _min_width_of_points(xy[:, :2])
                assert w_col <= PICK_TARGET_MAX_WIDTH_M, f"{category} seed {seed} {pose}: {w_col * 1e3:.1f} mm"
                assert w_vis <= PICK_TARGET_MAX_WIDTH_M, f"{category} seed {seed} {pose}: visual {w_vis * 1e3:.1f} mm"


def test_sizes_masses_and_frictions_lie_in_the_category_ranges() -> None:
    """Masses and sliding friction are drawn inside each category's ranges; shoes are 16-24 cm long."""
    for category in CATEGORIES:
        props = category_properties(category)
        for seed in range(10):
            obj = make_waste_object(category, np.random.default_rng(seed))
            lo, hi = props.mass_range_kg
            assert lo - 1e-12 <= obj.mass_kg <= hi + 1e-12, f"{category}: {obj.mass_kg} kg"
            flo, fhi = props.sliding_friction_range
            assert flo <= obj.friction[0] <= fhi
            assert np.all(np.linalg.eigvalsh(obj.inertia_full_kgm2) > 0)
            assert set(obj.rest_pose_names) <= set(props.rest_poses), f"{category}: {obj.rest_pose_names}"
            if category == "shoe":
                lo_m, hi_m = obj.aabb_m()
                assert 0.16 <= (hi_m - lo_m).max() <= 0.25


def test_the_origin_is_the_centre_of_mass_of_the_visual_mesh() -> None:
    """The object frame origin is the centre of mass of the (uniform) visual solid."""
    for category in CATEGORIES:
        obj = make_waste_object(category, np.random.default_rng(7))
        assert obj.visual_mesh.is_watertight, category
        assert np.linalg.norm(obj.visual_mesh.center_mass) < 1e-6, category


def test_walls_of_hollow_objects_stand_on_the_base_not_on_the_belt() -> None:
    """Upright cups and tubs touch the belt with their base part only (walls stand on the base), and a flat
    tape roll with a tripod of 3 of its 12 wall boxes: few contacts per object."""
    down = np.array([[0.0, 0.0, -1.0]])
    for category, touching in [("paper_cup", 1), ("glass_cup", 1), ("ceramic_cup", 1), ("plastic_container", 1),
                               ("tape", 3)]:
        for seed in range(10):
            obj = make_waste_object(category, np.random.default_rng(seed))
            lowest = obj.support_m(down)[0]
            reach = np.array([p.support_m(down)[0] for p in obj.collision_parts])
            assert int(np.sum(reach > lowest - 1e-4)) == touching, f"{category} seed {seed}"


# ----------------------------------------------------------------------------- hollow collision shapes
def _drop_ball_into(obj: WasteObject, ball_radius_m: float = 0.005) -> tuple[np.ndarray, float, float]:
    """Drop a small ball (a bottle cap: 5 g, same contact softness as waste objects) on the axis of an
    upright object, 3 cm above its top. Returns (ball position relative to the object's axis foot after
    1 s, top of the object z, how far the object moved vertically)."""
    spec = _belt_spec(0.3, 0.3)
    z_obj = spawn_height_m(obj, (1, 0, 0, 0))
    add_waste_body(spec, obj, name="vessel", pos_m=(0, 0, z_obj), quat_wxyz=(1, 0, 0, 0))
    top_z = z_obj + obj.aabb_m()[1][2]
    ball = spec.worldbody.add_body(name="ball", pos=[0.0, 0.0, top_z + 0.03])
    ball.add_freejoint()
    ball.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[ball_radius_m, 0, 0], mass=0.005,
                  friction=[0.5, 0.005, 0.0001], solref=list(OBJECT_SOLREF))
    model = spec.compile()
    data = mujoco.MjData(model)
    for _ in range(500):
        mujoco.mj_step(model, data)
    vessel = data.body("vessel").xpos
    return data.body("ball").xpos - vessel * [1, 1, 0], top_z, float(vessel[2] - z_obj)


@pytest.mark.parametrize("category", ["paper_cup", "glass_cup", "ceramic_cup", "plastic_container"])
def test_a_10mm_ball_dropped_into_an_open_vessel_rests_on_its_inner_floor(category: str) -> None:
    """MuJoCo collides a mesh as its hull (a ball would stay on the rim); with wall primitives a 10 mm ball
    falls into the cavity and rests on the inner floor (the base part), below the rim, and the vessel
    stays put on the belt (no tunnelling through the base)."""
    r = 0.005
    for seed in range(5):
        obj = make_waste_object(category, np.random.default_rng(seed))
        ball, top_z, moved_m = _drop_ball_into(obj, r)
        floor_z = spawn_height_m(obj, (1, 0, 0, 0)) + obj.collision_parts[0].support_m(np.array([[0, 0, 1.0]]))[0]
        where = f"{category} seed {seed}"
        assert ball[2] < top_z - 0.02, f"{where}: ball at z {ball[2]:.3f}, rim at {top_z:.3f}"
        assert abs(ball[2] - (floor_z + r)) < 0.001, f"{where}: ball at {ball[2]:.4f}, floor at {floor_z:.4f}"
        assert np.hypot(ball[0], ball[1]) < 0.04, f"{where}: ball left the vessel"
        assert abs(moved_m) < 0.001, f"{where}: vessel moved {moved_m * 1e3:.1f} mm"


def test_a_10mm_ball_dropped_into_a_tape_roll_falls_through_its_hole() -> None:
    """A flat tape roll is an annulus: a 10 mm ball dropped on its axis falls through the hole to the belt."""
    r = 0.005
    for seed in range(5):
        obj = make_waste_object("tape", np.random.default_rng(seed))
        ball, top_z, moved_m = _drop_ball_into(obj, r)
        assert abs(ball[2] - r) < 0.001, f"seed {seed}: ball at z {ball[2]:.4f}, roll top at {top_z:.3f}"
        inner_r = min(np.linalg.norm(p.pos_m[:2]) - p.size[0] for p in obj.collision_parts)
        assert np.hypot(ball[0], ball[1]) < inner_r, f"seed {seed}: ball outside the hole"
        assert abs(moved_m) < 0.001, f"seed {seed}: roll moved {moved_m * 1e3:.1f} mm"


# ----------------------------------------------------------------------------- determinism
def test_same_seed_gives_identical_objects_and_different_seeds_different_sizes() -> None:
    """Same rng state -> identical mesh, texture, parts and properties; other seeds -> other sizes."""
    for category in CATEGORIES:
        a = make_waste_object(category, np.random.default_rng(42))
        b = make_waste_object(category, np.random.default_rng(42))
        np.testing.assert_array_equal(a.visual_mesh.vertices, b.visual_mesh.vertices)
        np.testing.assert_array_equal(a.visual_mesh.faces, b.visual_mesh.faces)
        assert _fingerprint(a) == _fingerprint(b), category
        extents = {tuple(np.round(np.subtract(*make_waste_object(category, np.random.default_rng(s)).aabb_m()[::-1]), 6))
                   for s in range(5)}
        assert len(extents) == 5, f"{category}: seeds gave repeated sizes"


def test_objects_are_identical_across_processes() -> None:
    """The same seed gives the same object in a fresh interpreter (no hidden global randomness)."""
    code = (
        "import numpy as np, sys; sys.path.insert(0, {root!r})\n"
        "from tests.cell.test_waste_objects import _fingerprint\n"
        "from cell.waste import CATEGORIES, make_waste_object\n"
        "print(' '.join(_fingerprint(make_waste_object(c, np.random.default_rng(3))) for c in CATEGORIES))\n"
    ).format(root=str(Path(__file__).resolve().parents[2]))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    here = [_fingerprint(make_waste_object(c, np.random.default_rng(3))) for c in CATEGORIES]
    assert out == here


def test_an_unknown_category_is_rejected_with_the_valid_names() -> None:
    """A typo in a category name fails loudly and lists the valid categories."""
    with pytest.raises(UnknownCategoryError) as err:
        make_waste_object("plastic_botle", np.random.default_rng(0))
    message = str(err.value)
    assert "plastic_botle" in message and all(c in message for c in CATEGORIES)
    assert isinstance(err.value, ValueError)


# ----------------------------------------------------------------------------- catalog
def _write_catalog(tmp: Path, entries: object) -> Path:
    (tmp / "catalog.json").write_text(json.dumps(entries))
    return tmp


def test_a_catalog_of_stl_and_obj_meshes_loads_with_scale_and_mass(tmp_path: Path) -> None:
    """A box in millimetres (STL, scale 0.001) and a cylinder in metres (OBJ, default mass) load as objects
    of the right size in metres, centred at their centre of mass, with the given or typical mass."""
    trimesh.creation.box(extents=(60.0, 40.0, 20.0)).export(tmp_path / "box_mm.stl")
    trimesh.creation.cylinder(radius=0.03, height=0.1, sections=24).export(tmp_path / "can.obj")
    _write_catalog(tmp_path, {"objects": [
        {"mesh": "box_mm.stl", "category": "paper_box", "scale": 0.001, "mass": 0.05},
        {"mesh": "can.obj", "category": "metal_can"},
        {"mesh": "can.obj", "category": "other"},
    ]})
    box, can, other = load_catalog(tmp_path)
    lo, hi = box.aabb_m()
    np.testing.assert_allclose(np.sort(hi - lo), [0.02, 0.04, 0.06], atol=1e-6)
    np.testing.assert_allclose(box.visual_mesh.center_mass, 0.0, atol=1e-9)
    assert box.mass_kg == pytest.approx(0.05) and box.category == "paper_box"
    assert can.mass_kg == pytest.approx(category_properties("metal_can").typical_mass_kg)
    volume = np.pi * 0.03**2 * 0.1 * (24 / (2 * np.pi)) * np.sin(2 * np.pi / 24)  # 24-gon prism
    assert other.mass_kg == pytest.approx(300.0 * volume, rel=1e-6)
    assert box.source.endswith("box_mm.stl") and len(box.rest_quats_wxyz) >= 1
    # a user object rests on the belt like a procedural one
    spec = _belt_spec(0.5, 0.5)
    for i, obj in enumerate((box, can)):
        q = obj.rest_quats_wxyz[0]
        add_waste_body(spec, obj, name=f"u{i}", pos_m=(0.3 * i, 0, spawn_height_m(obj, q, 0.003)), quat_wxyz=q)
    model = spec.compile()
    data = mujoco.MjData(model)
    for _ in range(500):
        mujoco.mj_step(model, data)
    assert np.abs(data.qvel).max() < 0.005


def test_malformed_catalog_json_names_the_file(tmp_path: Path) -> None:
    """A catalog.json that is not JSON fails with its path and the parse position."""
    (tmp_path / "catalog.json").write_text('{"objects": [ {"mesh": "a.stl",, } ]}')
    with pytest.raises(CatalogError, match=r"catalog\.json: malformed JSON at line 1"):
        load_catalog(tmp_path)


def test_a_missing_mesh_file_names_the_entry_and_the_file(tmp_path: Path) -> None:
    """An entry whose mesh file does not exist fails naming the entry index and the missing file."""
    trimesh.creation.box().export(tmp_path / "ok.stl")
    _write_catalog(tmp_path, {"objects": [{"mesh": "ok.stl"}, {"mesh": "nothere.obj", "category": "toy"}]})
    with pytest.raises(CatalogError, match=r"objects\[1\].*nothere\.obj.*does not exist"):
        load_catalog(tmp_path)


def test_an_unknown_catalog_category_names_it_and_lists_the_valid_ones(tmp_path: Path) -> None:
    """An entry with a category outside the 13 (+ "other") fails naming the category and the valid names."""
    trimesh.creation.box().export(tmp_path / "a.stl")
    _write_catalog(tmp_path, {"objects": [{"mesh": "a.stl", "category": "banana_peel"}]})
    with pytest.raises(CatalogError) as err:
        load_catalog(tmp_path)
    message = str(err.value)
    assert "objects[0]" in message and "a.stl" in message and "banana_peel" in message
    assert all(c in message for c in CATEGORIES) and "other" in message


@pytest.mark.parametrize(
    "catalog, files, pattern",
    [
        (None, {}, r"does not exist"),
        ({"things": []}, {}, r'"objects" list'),
        ({"objects": {"mesh": "a.stl"}}, {}, r'"objects" list'),
        ({"objects": ["a.stl"]}, {}, r"objects\[0\] must be an object"),
        ({"objects": [{"category": "toy"}]}, {}, r'objects\[0\] has no "mesh"'),
        ({"objects": [{"mesh": "a.stl", "scale": 0}]}, {"a.stl": "box"}, r'"scale" must be a positive number'),
        ({"objects": [{"mesh": "a.stl", "mass": -1}]}, {"a.stl": "box"}, r'"mass" must be a positive number'),
        ({"objects": [{"mesh": "bad.stl"}]}, {"bad.stl": "garbage"}, r"bad\.stl"),
        ({"objects": [{"mesh": "flat.obj"}]}, {"flat.obj": "flat"}, r"flat\.obj"),
    ],
    ids=["no_catalog", "no_objects", "objects_not_list", "entry_not_object", "no_mesh", "zero_scale",
         "negative_mass", "unreadable_mesh", "empty_mesh"],
)
def test_bad_catalogs_fail_with_a_catalog_error_that_says_what_is_wrong(
    tmp_path: Path, catalog: object, files: dict[str, str], pattern: str
) -> None:
    """Every kind of bad catalog raises CatalogError (a ValueError) with a message naming the problem."""
    for name, kind in files.items():
        if kind == "box":
            trimesh.creation.box().export(tmp_path / name)
        elif kind == "garbage":
            (tmp_path / name).write_bytes(b"\x00\x01 this is not a mesh \xff" * 3)
        else:  # a single flat triangle
            (tmp_path / name).write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    if catalog is not None:
        _write_catalog(tmp_path, catalog)
    with pytest.raises(CatalogError, match=pattern):
        load_catalog(tmp_path)
