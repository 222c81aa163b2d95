"""How waste objects appear in a MuJoCo model: names, collision bits, inertia, rendering."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; only effective if mujoco is not loaded yet

import mujoco
import numpy as np
import pytest

from cell.physics import GROUP_COLLISION, GROUP_VISUAL, OBJECT_CONAFFINITY, OBJECT_CONTYPE
from cell.waste import CATEGORIES, WasteError, WasteObject, add_waste_body, make_waste_object, spawn_height_m


def _scene(objs: list[WasteObject]) -> tuple[mujoco.MjSpec, mujoco.MjModel]:
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(name="belt", type=mujoco.mjtGeom.mjGEOM_BOX, size=[1.5, 1.5, 0.02], pos=[0, 0, -0.02])
    for i, obj in enumerate(objs):
        q = obj.rest_quats_wxyz[0]
        add_waste_body(spec, obj, name=f"w{i}", pos_m=((i % 5 - 2) * 0.3, (i // 5 - 1) * 0.35,
                                                         spawn_height_m(obj, q)), quat_wxyz=q)
    return spec, spec.compile()


@pytest.fixture(scope="module")
def scene() -> tuple[list[WasteObject], mujoco.MjModel]:
    rng = np.random.default_rng(11)
    objs = [make_waste_object(c, rng) for c in CATEGORIES]
    return objs, _scene(objs)[1]


def test_every_geom_of_a_waste_body_carries_its_name_and_maps_back_to_it(scene) -> None:
    """Geoms are named "<body>_visual" / "<body>_col<i>", so a geom id or name leads to its object."""
    objs, model = scene
    for i, obj in enumerate(objs):
        body_id = model.body(f"w{i}").id
        geom_ids = np.flatnonzero(model.geom_bodyid == body_id)
        names = [model.geom(g).name for g in geom_ids]
        assert names == [f"w{i}_visual"] + [f"w{i}_col{k}" for k in range(len(obj.collision_parts))]


def test_the_visual_mesh_never_collides_and_the_collision_parts_are_invisible(scene) -> None:
    """Visual geom: no contacts, group 1. Collision parts: object collision bits, group 3, alpha 0."""
    objs, model = scene
    for i, obj in enumerate(objs):
        vis = model.geom(f"w{i}_visual")
        assert vis.contype[0] == 0 and vis.conaffinity[0] == 0 and vis.group[0] == GROUP_VISUAL
        for k in range(len(obj.collision_parts)):
            col = model.geom(f"w{i}_col{k}")
            assert col.contype[0] == OBJECT_CONTYPE and col.conaffinity[0] == OBJECT_CONAFFINITY
            assert col.group[0] == GROUP_COLLISION and col.rgba[3] == 0.0
            np.testing.assert_allclose(col.friction, obj.friction)


def test_body_mass_and_inertia_are_those_of_the_object(scene) -> None:
    """Explicit inertial: mass, centre of mass at the body origin, principal moments of the mesh inertia."""
    objs, model = scene
    for i, obj in enumerate(objs):
        body = model.body(f"w{i}")
        assert body.mass[0] == pytest.approx(obj.mass_kg)
        np.testing.assert_allclose(body.ipos, 0.0, atol=1e-12)
        np.testing.assert_allclose(np.sort(body.inertia), np.linalg.eigvalsh(obj.inertia_full_kgm2), rtol=1e-6)


def test_textured_objects_get_a_2d_texture_with_per_corner_texcoords(scene) -> None:
    """One 2D texture per textured object, and its visual mesh has texture coordinates."""
    objs, model = scene
    assert model.ntex == sum(o.texture_rgb is not None for o in objs)
    for i, obj in enumerate(objs):
        mesh_id = model.geom(f"w{i}_visual").dataid[0]
        assert model.mesh_texcoordnum[mesh_id] > 0
        mat = model.geom(f"w{i}_visual").matid[0]
        assert model.mat_rgba[mat][3] == pytest.approx(obj.rgba[3])


def test_segmentation_shows_the_visual_geom_of_each_object_and_no_collision_part(scene) -> None:
    """Seen from above, every object appears in the segmentation image through its visual geom only."""
    objs, model = scene
    try:
        renderer = mujoco.Renderer(model, 240, 320)
    except Exception as exc:  # no OpenGL on this machine
        pytest.skip(f"no offscreen rendering: {exc}")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = (0, 0, 0)
    cam.distance, cam.elevation, cam.azimuth = 2.6, -90.0, 90.0
    option = mujoco.MjvOption()
    option.geomgroup[GROUP_COLLISION] = 1  # even with the collision group switched on
    renderer.enable_segmentation_rendering()
    renderer.update_scene(data, camera=cam, scene_option=option)
    seg = renderer.render()
    renderer.close()
    geoms = {int(g) for g in np.unique(seg[..., 0][seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM])}
    names = {model.geom(g).name for g in geoms}
    for i in range(len(objs)):
        assert f"w{i}_visual" in names
    assert not any("_col" in n for n in names)


def test_a_waste_body_must_be_a_top_level_body() -> None:
    """MuJoCo only allows free joints in children of the world body: other parents fail early."""
    spec = mujoco.MjSpec()
    shelf = spec.worldbody.add_body(name="shelf")
    obj = make_waste_object("metal_can", np.random.default_rng(0))
    with pytest.raises(WasteError, match="world body"):
        add_waste_body(spec, obj, name="can", pos_m=(0, 0, 0.1), parent=shelf)
