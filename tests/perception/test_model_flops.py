"""The FLOP count of a forward pass, and the inference benchmark that divides it by the time."""

from __future__ import annotations

import json

import torch
from torch import nn

from perception import benchmark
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


def test_the_benchmark_reports_the_rate_of_each_precision_and_of_a_matmul(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(benchmark, "MATMUL_SIZE", 64)
    torch.manual_seed(0)
    config = ModelConfig("cegrnet", channels=4)
    weights = tmp_path / "w.pt"
    save_weights(weights, build_model(config), config)
    out = tmp_path / "bench.json"
    assert benchmark.main(["--weights", str(weights), "--repeats", "1", "--json", str(out)]) == 0
    entry = json.loads(out.read_text())[0]
    assert entry["matmul_gflops"]["fp32"] > 0 and entry["matmul_gflops"]["bf16"] > 0
    gflop = sum(convolution_flops(build_model(config), (1, 4, 224, 224)).values()) / 1e9
    assert entry["gflop_per_pass"] == gflop
    for precision in ("fp32", "fast"):
        assert entry[precision]["gflops"] == gflop / entry[precision]["ms_median"] * 1e3
    assert "GFLOP per pass" in capsys.readouterr().out


def test_the_benchmark_times_an_emulated_fast_path_with_fewer_passes(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(benchmark, "MATMUL_SIZE", 64)
    monkeypatch.setattr(benchmark, "REPEATS", 4)
    monkeypatch.setattr(benchmark, "EMULATED_REPEATS", 2)
    monkeypatch.setattr(benchmark.fast_path, "bf16_supported", lambda cpuinfo_text=None: False)
    config = ModelConfig("grconvnet", channels=4)
    weights = tmp_path / "w.pt"
    save_weights(weights, build_model(config), config)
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
