"""Layout conversion: Cornell -> cell -> Jacquard -> cell keeps every grasp within 1 px; errors name files."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from perception import convert as convert_cli
from perception.exceptions import DatasetError, EmptyDatasetError
from perception.formats import cell_format, cornell
from perception.formats.autodetect import LazySamples, detect_layout, iter_samples
from perception.grasp_rectangle import GraspRectangle

H, W = 60, 80


def scene(seed=0, n=4):
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:H, 0:W]
    rgb = np.stack([(127 + 90 * np.sin(u / 9.0 + k) * np.cos(v / 11.0)) for k in range(3)], -1).astype(np.uint8)
    depth = (0.7 + 0.03 * np.sin(u / 13.0)).astype(np.float32)
    rects = [GraspRectangle(tuple(rng.uniform(15, 45, 2)), rng.uniform(-math.pi / 2, math.pi / 2),
                            rng.uniform(10, 30), rng.uniform(4, 10)) for _ in range(n)]
    return rgb, depth, rects


def write_cornell(root, n_samples=3):
    originals = {}
    for i in range(n_samples):
        rgb, depth, rects = scene(i)
        stem = f"pcd{100 + i:04d}"
        cornell.write_cornell_sample(root / "01", stem, rgb=rgb, depth_m=depth, rectangles=rects)
        originals[stem] = rects
    return originals


def assert_within_px(got, expected, atol_px):
    assert len(got) == len(expected)
    for g, e in zip(got, expected):
        np.testing.assert_allclose(g.corners(), e.corners(), atol=atol_px)


def test_cornell_to_cell_to_jacquard_to_cell_keeps_every_rectangle_within_1_px(tmp_path):
    originals = write_cornell(tmp_path / "cornell")
    steps = [("cell", "cornell"), ("jacquard", "cell"), ("cell2", "jacquard")]
    src = tmp_path / "cornell"
    for name, expected_source in steps:
        dst = tmp_path / name
        assert detect_layout(src) == expected_source
        result = convert_cli.convert(src, dst, to=name.rstrip("2"), progress=False)
        assert result.samples == 3 and result.rectangles == 12
        src = dst
    assert detect_layout(src) == "cell"
    samples = list(iter_samples(src))
    assert len(samples) == 3
    # Scenes are numbered in source order, which is sorted path order at every step.
    for sample, stem in zip(samples, sorted(originals)):
        record = json.loads((sample.directory / "scene.json").read_text())
        assert record["source_image_id"] == sample.image_id  # via Jacquard stems "scene_XXXXX"
        assert sample.rgb.shape == (H, W, 3) and sample.depth_m.shape == (H, W)
        assert_within_px(sample.rectangles, originals[stem], atol_px=1.0)


def test_the_cli_converts_and_writes_a_json_summary(tmp_path, capsys):
    write_cornell(tmp_path / "src", 2)
    summary = tmp_path / "summary.json"
    rc = convert_cli.main(["--to", "jacquard", str(tmp_path / "src"), str(tmp_path / "dst"), "--no-progress",
                           "--summary-json", str(summary)])
    assert rc == 0 and "converted 2 samples" in capsys.readouterr().out
    assert json.loads(summary.read_text())["source_layout"] == "cornell"
    assert detect_layout(tmp_path / "dst") == "jacquard"


@pytest.mark.parametrize("case", ["missing", "same", "inside", "empty"])
def test_the_cli_refuses_bad_paths_with_a_message_naming_them(tmp_path, capsys, case):
    write_cornell(tmp_path / "src", 1)
    (tmp_path / "nothing").mkdir()
    src, dst = {"missing": ("absent", "dst"), "same": ("src", "src"), "inside": ("src", "src/out"),
                "empty": ("nothing", "dst")}[case]
    rc = convert_cli.main(["--to", "cell", str(tmp_path / src), str(tmp_path / dst), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and str(tmp_path / src) in err
    assert {"missing": "does not exist", "same": "same directory", "inside": "inside the source",
            "empty": "no sample of any known layout"}[case] in err


def test_an_unknown_target_layout_is_refused_and_help_works():
    help_run = subprocess.run([sys.executable, "-m", "perception.convert", "--help"], capture_output=True, text=True)
    assert help_run.returncode == 0 and "--to {cornell,jacquard,cell}" in help_run.stdout
    bad = subprocess.run([sys.executable, "-m", "perception.convert", "--to", "coco", "a", "b"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "invalid choice: 'coco'" in bad.stderr
    with pytest.raises(convert_cli.ConversionError, match="unknown target layout"):
        convert_cli.convert("a", "b", to="coco")


def write_cell_scene(root):
    rgb, depth, rects = scene(0)
    rects = [r.with_(category=3) for r in rects]
    cell_format.write_cell_sample(root / "scene_00000", rgb=rgb, depth_m=depth, rectangles=rects)
    return root / "scene_00000", rects


def test_a_cell_scene_round_trips_with_categories_and_the_scene_id_as_object_key(tmp_path):
    scene_dir, rects = write_cell_scene(tmp_path)
    (sample,) = list(cell_format.iter_cell(tmp_path))
    assert sample.image_id == sample.object_key == "scene_00000"
    assert [r.category for r in sample.rectangles] == [3] * 4
    assert_within_px(sample.rectangles, rects, atol_px=1e-5)


@pytest.mark.parametrize("broken, reason", [("depth.tiff", "missing depth TIFF"), ("rgb.png", "corrupt"),
                                            ("grasps.txt", "line 2")])
def test_a_missing_or_corrupt_file_gives_an_error_naming_it(tmp_path, broken, reason):
    scene_dir, _ = write_cell_scene(tmp_path)
    path = scene_dir / broken
    if broken == "depth.tiff":
        path.unlink()
    elif broken == "rgb.png":
        path.write_bytes(b"not a png at all")
    else:
        path.write_text("10 10 0.1 20 5 1\n10 10 0.1 twenty 5 1\n")
    with pytest.raises(DatasetError, match=reason) as info:
        list(iter_samples(tmp_path))
    assert info.value.path == path and str(path) in str(info.value)


def test_an_empty_or_ambiguous_directory_gives_a_clear_error_naming_it(tmp_path):
    with pytest.raises(EmptyDatasetError, match="no sample of any known layout") as info:
        list(iter_samples(tmp_path))
    assert info.value.path == tmp_path
    write_cell_scene(tmp_path)
    write_cornell(tmp_path / "extra", 1)
    with pytest.raises(DatasetError, match="several layouts"):
        detect_layout(tmp_path)
    with pytest.raises(DatasetError, match="not a directory"):
        detect_layout(tmp_path / "absent")


def test_lazy_samples_read_the_same_samples_and_object_keys_as_the_readers(tmp_path):
    write_cornell(tmp_path / "cornell", 3)
    convert_cli.convert(tmp_path / "cornell", tmp_path / "jac", to="jacquard", progress=False)
    for root in (tmp_path / "cornell", tmp_path / "jac"):
        lazy, eager = LazySamples(root), list(iter_samples(root))
        assert len(lazy) == len(eager) and lazy.object_keys() == [s.object_key for s in eager]
        assert [s.image_id for s in lazy] == [s.image_id for s in eager]
        np.testing.assert_array_equal(lazy[-1].rgb, eager[-1].rgb)
