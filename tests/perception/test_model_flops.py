"""The FLOP count of a forward pass, and the inference benchmark that divides it by the time."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from torch import nn

from perception import benchmark, fast_path
from perception.model_flops import convolution_flops
from perception.models import ModelConfig, build_model
from perception.weights_io import save_weights


def test_convolution_flops_counts_two_per_multiply_add():
    model = nn.Sequential(nn.Conv2d(2, 3, 3, padding=1), nn.ConvTranspose2d(3, 2, 4, stride=2, padding=1))
    flops = convolution_flops(model, (1, 2, 5, 5))
    # conv: 3 x 5 x 5 outputs, each 2 x 3 x 3 multiply-adds; transposed: 3 x 5 x 5 inputs, each 2 x 4 x 4.
    assert flops == {"0": 2 * 75 * 18, "1": 2 * 75 * 32}
    assert model.training  # the count leaves the mode as it found it


def test_the_last_transposed_convolution_is_a_third_of_cegrnet():
    flops = convolution_flops(build_model(ModelConfig("cegrnet")), (1, 4, 224, 224))
    assert flops["decoder.up.6"] == 2 * 224 * 224 * 32 * 32 * 81  # 9 x 9, 32 -> 32 channels at full size
    assert 20e9 < sum(flops.values()) < 26e9
    assert max(flops, key=flops.get) == "decoder.up.6"


def _saved_narrow_network(tmp_path, name: str):
    """A 4-channel network of `name` with fresh weights, saved to tmp_path / "w.pt": (path, config)."""
    config = ModelConfig(name, channels=4)
    weights = tmp_path / "w.pt"
    save_weights(weights, build_model(config), config)
    return weights, config


def test_the_benchmark_reports_the_rate_of_each_precision_and_of_a_matmul(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(benchmark, "MATMUL_SIZE", 64)
    torch.manual_seed(0)
    weights, config = _saved_narrow_network(tmp_path, "cegrnet")
    out = tmp_path / "bench.json"
    assert benchmark.main(["--weights", str(weights), "--repeats", "1", "--json", str(out)]) == 0
    entry = json.loads(out.read_text())[0]
    assert entry["matmul_gflops"]["fp32"] > 0 and entry["matmul_gflops"]["bf16"] > 0
    gflop = sum(convolution_flops(build_model(config), (1, 4, 224, 224)).values()) / 1e9
    assert entry["gflop_per_pass"] == gflop
    for precision in ("fp32", "fast"):
        assert entry[precision]["gflops"] == gflop / entry[precision]["ms_median"] * 1e3
    assert "GFLOP per pass" in capsys.readouterr().out
    assert entry["freed_memory_kept"] is fast_path.keep_freed_memory()  # on by default, as in the cell


def test_the_benchmark_times_an_emulated_fast_path_with_fewer_passes(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(benchmark, "MATMUL_SIZE", 64)
    monkeypatch.setattr(benchmark, "REPEATS", 4)
    monkeypatch.setattr(benchmark, "EMULATED_REPEATS", 2)
    monkeypatch.setattr(benchmark.fast_path, "bf16_supported", lambda cpuinfo_text=None: False)
    weights, config = _saved_narrow_network(tmp_path, "grconvnet")
    out = tmp_path / "bench.json"
    assert benchmark.main(["--weights", str(weights), "--quiet", "--json", str(out)]) == 0
    entry = json.loads(out.read_text())[0]
    assert (entry["fp32"]["runs"], entry["fast"]["runs"]) == (4, 2)
    assert entry["matmul_size"] == {"fp32": 64, "bf16": 16} and entry["bf16_in_hardware"] is False
    assert "timed with 2 passes" in capsys.readouterr().out
    assert benchmark.main(["--weights", str(weights), "--quiet", "--repeats", "3", "--json", str(out)]) == 0
    entry = json.loads(out.read_text())[0]
    assert (entry["fp32"]["runs"], entry["fast"]["runs"]) == (3, 3)  # --repeats sets both


def test_matmul_rates_print_as_whole_numbers_or_three_digits():
    assert [benchmark.rate_text(x) for x in (1834.6, 176.2, 1.2449, 0.0421)] == ["1835", "176", "1.24", "0.0421"]


def _top(u: float, v: float, theta_deg: float, gap: float | None = 0.1, confidence: float = 0.9):
    from perception.grasp_rectangle import GraspRectangle

    rect = GraspRectangle(center_uv_px=(u, v), theta_rad=math.radians(theta_deg), width_px=20.0, jaw_px=10.0,
                          quality=0.9, category=1)
    return benchmark.TopGrasp(rect, gap, confidence)


def test_agreement_counts_each_miss_with_its_kind_and_the_reference_margin():
    reference = [_top(50, 50, 10), _top(80, 20, 0, gap=0.001), _top(30, 30, 40, confidence=0.1), None, _top(5, 5, 0)]
    fast = [_top(51, 51, 13), _top(150, 120, 30), _top(30, 31, 52), None, None]
    a = benchmark.agreement(fast, reference)
    assert (a["images"], a["compared"], a["one_side_missing"], a["within_2px_5deg"]) == (5, 3, 1, 1)
    assert [(m["image"], m["kind"]) for m in a["misses"]] == [(1, "peak order"), (2, "angle")]
    assert a["misses"][0]["reference_score_gap"] == 0.001 and a["misses"][1]["reference_angle_confidence"] == 0.1
    assert a["misses"][1]["angle_deg"] == pytest.approx(12.0)
    assert benchmark.miss_text(a["misses"][0]) == "peak order, 122.1 px away; fp32's two best scores 0.0010 apart"
    assert benchmark.miss_text(a["misses"][1]).startswith("angle, 12.0 deg off")


def test_the_top_grasp_score_gap_is_the_first_ranking_score_less_the_second():
    from perception.grasp_decoding import DEFAULT_RANKING, decode_grasps, postprocess, ranking_scores

    s = 64
    yy, xx = np.mgrid[0:s, 0:s]
    quality = 0.9 * np.exp(-((yy - 20) ** 2 + (xx - 20) ** 2) / 20.0) + 0.6 * np.exp(-((yy - 45) ** 2 + (xx - 40) ** 2) / 20.0)
    raw = {"quality": quality[None, None], "cos2": np.ones((1, 1, s, s)), "sin2": np.zeros((1, 1, s, s)),
           "width": np.full((1, 1, s, s), 0.2), "class_logits": np.zeros((1, 14, s, s))}
    top = benchmark.top_grasp(raw)
    maps = postprocess(raw, index=0)
    first, second = decode_grasps(maps, max_grasps=2)
    scores = ranking_scores(maps, np.array([[20, 20], [45, 40]]), DEFAULT_RANKING)
    assert (top.rectangle.u_px, top.rectangle.v_px) == (first.u_px, first.v_px) == (20.0, 20.0)
    assert (second.u_px, second.v_px) == (40.0, 45.0)
    assert top.score_gap == pytest.approx(scores[0] - scores[1]) and top.score_gap > 0.2
    assert top.angle_confidence == pytest.approx(1.0, abs=1e-3)


def test_the_benchmark_checks_agreement_on_the_split_it_is_given(tiny_dataset, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(benchmark, "MATMUL_SIZE", 64)
    torch.manual_seed(0)
    weights, config = _saved_narrow_network(tmp_path, "grconvnet")
    out = tmp_path / "bench.json"
    assert benchmark.main(["--weights", str(weights), "--data", str(tiny_dataset), "--split", "all", "--images", "2",
                           "--repeats", "1", "--quiet", "--json", str(out)]) == 0
    entry = json.loads(out.read_text())[0]
    assert entry["agreement"]["images"] == 2 and isinstance(entry["agreement"]["misses"], list)
    assert entry["agreement_fft"]["within_2px_5deg"] + entry["agreement_fft"]["one_side_missing"] <= 2
    assert "on 2 test images (all split)" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        benchmark.main(["--weights", str(weights), "--data", str(tiny_dataset), "--split", "train"])
