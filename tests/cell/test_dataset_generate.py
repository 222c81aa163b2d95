"""The dataset generator: files per scene, resuming, reproducibility, the card, verification, CLI errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from cell.dataset.generate import SCENE_FILES, DatasetConfig, main, run, scene_name
from cell.dataset.labels import REJECTION_CHECKS
from perception.formats.image_files import read_depth_tiff

SIZE = dict(width_px=320, height_px=240)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds") / "a"
    card = run(DatasetConfig(out=str(out), scenes=3, seed=5, **SIZE), progress=False)
    return out, card


def test_three_scenes_write_every_file(dataset):
    out, card = dataset
    for i in range(3):
        d = out / scene_name(i)
        assert all((d / f).is_file() for f in SCENE_FILES)
        depth = read_depth_tiff(d / "depth.tiff")
        assert depth.dtype == np.float32 and depth.shape == (240, 320)
        assert 0.5 < float(np.median(depth)) < 1.0  # metres: the belt is 0.8 m below the camera
        inst = np.asarray(Image.open(d / "instances.png"))
        boxes = json.loads((d / "boxes.json").read_text())["objects"]
        assert {b["id"] for b in boxes} == set(np.unique(inst)) - {0}
        for b in boxes:
            vs, us = np.nonzero(inst == b["id"])
            assert b["bbox_xyxy_px"] == [us.min(), vs.min(), us.max(), vs.max()]
        for line in (d / "grasps.txt").read_text().splitlines():
            u, v, theta, w, jaw, cat = line.split()
            assert 0 <= float(u) < 320 and 0 <= float(v) < 240 and -1.58 < float(theta) < 1.58
            assert float(w) > 0 and float(jaw) > 0 and 1 <= int(cat) <= 13
            assert inst[int(round(float(v))), int(round(float(u)))] > 0  # the centre lies on an object
        scene = json.loads((d / "scene.json").read_text())
        assert np.asarray(scene["K"]).shape == (3, 3) and np.asarray(scene["T_world_cam"]).shape == (4, 4)
        assert 3 <= len(scene["objects"]) <= 10
    assert (out / "dataset_card.json").is_file() and (out / "README.md").is_file()


def test_the_card_counts_what_is_on_disk(dataset):
    out, card = dataset
    stats = card["statistics"]
    n_rect = sum(len((out / scene_name(i) / "grasps.txt").read_text().splitlines()) for i in range(3))
    assert stats["rectangles"] == n_rect > 0
    objects = [o for i in range(3) for o in json.loads((out / scene_name(i) / "scene.json").read_text())["objects"]
               if o["visible_px"] > 0]
    assert stats["objects"] == len(objects) == sum(stats["objects_per_category"].values())
    assert sum(stats["rectangles_per_category"].values()) == n_rect
    unlabelled = [o for o in objects if o["rectangles"] == 0]
    assert all(o["unlabelled_by"] in REJECTION_CHECKS for o in unlabelled)
    assert all(o["unlabelled_by"] is None for o in objects if o["rectangles"] > 0)
    assert sum(stats["unlabelled_objects_by_check"].values()) == len(unlabelled) \
        == sum(stats["objects_without_labels_per_category"].values()) == stats["objects"] - stats["objects_with_labels"]
    assert card == json.loads((out / "dataset_card.json").read_text())


def test_a_second_run_skips_complete_scenes_and_redoes_an_incomplete_one(dataset):
    out, _ = dataset
    before = (out / scene_name(1) / "rgb.png").read_bytes()
    card = run(DatasetConfig(out=str(out), scenes=3, seed=5, **SIZE), progress=False)
    assert card["generation"]["generated_this_run"] == 0 and card["generation"]["skipped_existing"] == 3
    (out / scene_name(1) / "grasps.txt").unlink()  # as if interrupted
    card = run(DatasetConfig(out=str(out), scenes=3, seed=5, **SIZE), progress=False)
    assert card["generation"]["generated_this_run"] == 1
    assert (out / scene_name(1) / "rgb.png").read_bytes() == before


def test_the_same_seed_gives_identical_files_and_another_seed_different_ones(dataset, tmp_path):
    out, _ = dataset
    same = tmp_path / "same"
    run(DatasetConfig(out=str(same), scenes=3, seed=5, **SIZE), progress=False)
    for i in range(3):
        for f in SCENE_FILES:
            assert (same / scene_name(i) / f).read_bytes() == (out / scene_name(i) / f).read_bytes(), (i, f)
    other = tmp_path / "other"
    run(DatasetConfig(out=str(other), scenes=1, seed=6, **SIZE), progress=False)
    assert (other / scene_name(0) / "rgb.png").read_bytes() != (out / scene_name(0) / "rgb.png").read_bytes()


def test_verify_runs_grasp_trials_and_reports_a_hold_fraction(tmp_path, capsys):
    out = tmp_path / "v"
    assert main(["--out", str(out), "--scenes", "2", "--seed", "3", "--size", "320x240", "--verify", "5",
                 "--no-progress"]) == 0
    v = json.loads((out / "dataset_card.json").read_text())["verification"]
    assert v["trials"] + v["unreachable"] == 5 and v["scenes_differing_from_disk"] == 0
    assert 0.0 <= v["hold_fraction"] <= 1.0
    assert "hold fraction" in capsys.readouterr().out


@pytest.mark.parametrize("args, message", [
    (["--scenes", "0"], "--scenes must be >= 1"),
    (["--workers", "0"], "--workers must be >= 1"),
    (["--size", "big"], "--size must look like"),
    (["--seed", "-1"], "--seed must be >= 0"),
])
def test_bad_arguments_give_a_clear_error(tmp_path, capsys, args, message):
    with pytest.raises(SystemExit) as exc:
        main(["--out", str(tmp_path / "x"), *args])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_an_unwritable_out_directory_gives_a_clear_error(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    with pytest.raises(SystemExit) as exc:
        main(["--out", str(blocker / "ds"), "--scenes", "1"])
    assert exc.value.code == 2
    assert f"cannot write {blocker / 'ds'}: {blocker} is not a folder" in capsys.readouterr().err


def test_the_perception_shim_runs_the_generator(tmp_path):
    from perception import make_dataset

    with pytest.raises(SystemExit) as exc:
        make_dataset.main(["--out", str(tmp_path / "x"), "--scenes", "-1"])
    assert exc.value.code == 2


def test_the_perception_reader_loads_the_scenes_with_pool_object_keys(dataset):
    from perception.formats.autodetect import detect_layout, iter_samples

    out, card = dataset
    assert detect_layout(out) == "cell"
    samples = list(iter_samples(out))
    assert len(samples) == 3
    assert sum(len(s.rectangles) for s in samples) == card["statistics"]["rectangles"]
    assert {s.object_key for s in samples} == {"pool_00000"}  # the three scenes share one object pool


def test_a_scene_does_not_depend_on_the_scenes_rendered_before_it():
    from cell.dataset.generate import SceneRenderer

    cfg = DatasetConfig(out="unused", scenes=12, seed=0, width_px=160, height_px=120)
    after_others = SceneRenderer(cfg, 0)
    for i in range(11):
        after_others.render(i)
    late = after_others.render(11)
    fresh = SceneRenderer(cfg, 0)
    first = fresh.render(11)  # (scene 11 came out differently before the sleep state was reset)
    after_others.close()
    fresh.close()
    assert [o["category"] for o in late.objects] == [o["category"] for o in first.objects]
    for a, b in zip(late.objects, first.objects):
        np.testing.assert_array_equal(a["pos_m"], b["pos_m"])
    assert [len(lab.rectangles) for lab in late.labels] == [len(lab.rectangles) for lab in first.labels]


def test_a_run_into_a_dataset_of_other_settings_or_more_scenes_is_refused(dataset, capsys):
    out, card = dataset
    before = (out / "dataset_card.json").read_text()
    for args, message in [(["--seed", "6", "--scenes", "3"], "seed 5 there, 6 now"),
                          (["--seed", "5", "--scenes", "3", "--size", "640x480"], "width_px 320 there, 640 now"),
                          (["--seed", "5", "--scenes", "2"], "give --scenes 3 or more")]:
        assert main(["--out", str(out), "--size", "320x240", *args]) == 2, args
        assert message in capsys.readouterr().err
    assert (out / "dataset_card.json").read_text() == before  # nothing rewritten
    assert json.loads((out / "dataset_settings.json").read_text())["seed"] == 5


def test_an_interrupted_run_is_checked_against_the_settings_written_before_its_first_scene(tmp_path, capsys):
    out = tmp_path / "a"
    run(DatasetConfig(out=str(out), scenes=1, seed=5, **SIZE), progress=False)
    (out / "dataset_card.json").unlink()  # as if interrupted before the card
    assert main(["--out", str(out), "--scenes", "1", "--seed", "7", "--size", "320x240"]) == 2
    assert "seed 5 there, 7 now" in capsys.readouterr().err
    (out / "dataset_settings.json").unlink()  # no record at all
    assert main(["--out", str(out), "--scenes", "1", "--seed", "5", "--size", "320x240"]) == 2
    assert "no record of the settings" in capsys.readouterr().err
