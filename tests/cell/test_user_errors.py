"""A user's mistake gives one clear error line (exit status 2), never a traceback."""

import json

import pytest
import trimesh

from cell.inspect import main as inspect_main


def _run(capsys, *args):
    with pytest.raises(SystemExit) as exc:
        inspect_main(list(args))
    assert exc.value.code == 2
    return capsys.readouterr().err


def test_a_negative_belt_speed_is_refused(capsys, tmp_path):
    err = _run(capsys, "--conveyor-speed", "-0.2", "--out", str(tmp_path))
    assert "belt speed must not be negative" in err and "Traceback" not in err


def test_a_malformed_catalog_is_named(capsys, tmp_path):
    (tmp_path / "catalog.json").write_text("{not json")
    err = _run(capsys, "--objects-dir", str(tmp_path), "--out", str(tmp_path / "o"))
    assert "catalog.json" in err


def test_a_missing_mesh_file_is_named(capsys, tmp_path):
    (tmp_path / "catalog.json").write_text(json.dumps({"objects": [{"mesh": "nothere.stl", "category": "metal_can"}]}))
    err = _run(capsys, "--objects-dir", str(tmp_path), "--out", str(tmp_path / "o"))
    assert "nothere.stl" in err


def test_an_unknown_category_is_named(capsys, tmp_path):
    trimesh.creation.box([0.05, 0.05, 0.05]).export(tmp_path / "a.stl")
    (tmp_path / "catalog.json").write_text(json.dumps({"objects": [{"mesh": "a.stl", "category": "banana_peel"}]}))
    err = _run(capsys, "--objects-dir", str(tmp_path), "--out", str(tmp_path / "o"))
    assert "banana_peel" in err


def test_a_missing_objects_dir_is_named(capsys, tmp_path):
    err = _run(capsys, "--objects-dir", str(tmp_path / "nope"), "--out", str(tmp_path / "o"))
    assert "nope" in err


def test_user_meshes_are_spawned_instead_of_procedural_objects(tmp_path):
    trimesh.creation.box([0.06, 0.04, 0.03]).export(tmp_path / "brick.stl")
    trimesh.creation.cylinder(radius=30, height=110).export(tmp_path / "can.obj")  # millimetres
    (tmp_path / "catalog.json").write_text(json.dumps({"objects": [
        {"mesh": "brick.stl", "category": "other", "mass": 0.05},
        {"mesh": "can.obj", "category": "metal_can", "scale": 0.001, "mass": 0.03}]}))
    out = tmp_path / "o"
    assert inspect_main(["--objects-dir", str(tmp_path), "--out", str(out), "--objects", "4",
                         "--width", "320", "--height", "240"]) == 0
    scene = json.loads((out / "scene.json").read_text())
    assert len(scene["objects"]) >= 2
    assert {o["category"] for o in scene["objects"]} <= {"other", "metal_can"}
    assert all(o["source"] != "procedural" for o in scene["objects"])


@pytest.mark.parametrize("module, args", [
    ("cell.run_episode", ["--seed", "-1"]),
    ("cell.compare", ["--seeds", "-1", "--planners", "oracle"]),
    ("cell.benchmark", ["--seed", "-1"]),
    ("cell.viewer.benchmark", ["--seed", "-1"]),
    ("control.benchmark", ["--seed", "-1"]),
])
def test_a_negative_seed_is_refused(capsys, module, args):
    import importlib

    with pytest.raises(SystemExit) as exc:
        code = importlib.import_module(module).main(args)
        raise SystemExit(code)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "seed" in err and "Traceback" not in err


def test_an_output_folder_under_a_file_is_refused_before_the_episode(capsys, tmp_path):
    from cell.run_episode import main as run_episode_main

    (tmp_path / "a_file").write_text("")
    with pytest.raises(SystemExit) as exc:
        run_episode_main(["--out", str(tmp_path / "a_file" / "episode")])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "argument --out: cannot write" in err and "Traceback" not in err
