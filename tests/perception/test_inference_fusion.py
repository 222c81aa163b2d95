"""The fused inference copy: BatchNorms folded into the convolutions, heads merged, the same maps."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from torch import nn

from perception import evaluate
from perception.grasp_network import GraspNetwork
from perception.models import MODEL_NAMES, ModelConfig, build_model, count_parameters
from perception.models.channel_exchange import SharedConvExchange
from perception.models import inference_fusion
from perception.models.inference_fusion import FoldedConvExchange, MergedHeads, fold_batchnorm, fuse_for_inference
from perception.weights_io import save_weights


def trained_looking(name: str, seed: int = 0) -> nn.Module:
    """A network whose BatchNorms have statistics and affine parameters far from their initial ones, and, in
    CE-GR-NET, own-half gammas under the threshold, so that channels are exchanged."""
    torch.manual_seed(seed)
    model = build_model(ModelConfig(name))
    g = torch.Generator().manual_seed(seed)
    for m in model.modules():
        if isinstance(m, nn.BatchNorm2d):
            c = m.num_features
            m.running_mean.copy_(torch.randn(c, generator=g) * 0.5)
            m.running_var.copy_(torch.rand(c, generator=g) * 2 + 0.2)
            sign = torch.where(torch.rand(c, generator=g) < 0.5, -1.0, 1.0)
            m.weight.data.copy_(sign * (torch.rand(c, generator=g) * 1.5 + 0.3))  # |gamma| over theta
            m.bias.data.copy_(torch.randn(c, generator=g) * 0.3)
    for m in model.modules():
        if isinstance(m, SharedConvExchange):
            m.bn_rgb.weight.data[:3] = 1e-3  # in the RGB branch's own half: taken from depth
            m.bn_depth.weight.data[-2:] = -1e-3  # in the depth branch's own half: taken from RGB
    return model.eval()


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_fused_copy_gives_the_same_maps(name):
    model = trained_looking(name)
    before = {k: v.clone() for k, v in model.state_dict().items()}
    fused = fuse_for_inference(model)
    x = torch.rand(2, 4, 64, 64, generator=torch.Generator().manual_seed(1)) * 2 - 1
    with torch.inference_mode():
        want, got = model(x), fused(x)
    assert list(got) == list(want)
    for key in want:
        assert got[key].shape == want[key].shape
        scale = want[key].abs().max().item()
        assert (got[key] - want[key]).abs().max().item() < 1e-4 * scale, key
    assert not any(isinstance(m, nn.BatchNorm2d) for m in fused.modules())
    assert sum(isinstance(m, MergedHeads) for m in fused.modules()) == 1
    assert all(torch.equal(v, before[k]) for k, v in model.state_dict().items()), "the model itself changed"
    assert model.training is False and not any(p.requires_grad for p in fused.parameters())


def test_fused_exchange_takes_the_channels_algorithm_1_chose():
    model = trained_looking("cegrnet")
    fused = fuse_for_inference(model)
    layers = [m for m in fused.modules() if isinstance(m, FoldedConvExchange)]
    assert len(layers) == 2
    for layer, original in zip(layers, model.exchange_layers):
        report = original.exchanged_channels()
        assert int(layer.rgb_from_depth.sum()) == report["rgb_from_depth"] == 3
        assert int(layer.depth_from_rgb.sum()) == report["depth_from_rgb"] == 2
    assert fused.exchange_report() == model.exchange_report()  # what evaluate reports of a fused network
    # Without the exchange the fused copy must differ: the test above would see a wrong mask.
    off = fuse_for_inference(model)
    for layer in off.modules():
        if isinstance(layer, FoldedConvExchange):
            layer.exchange = False
    x = torch.rand(1, 4, 32, 32, generator=torch.Generator().manual_seed(2))
    with torch.inference_mode():
        assert (off(x)["quality"] - fused(x)["quality"]).abs().max() > 1e-3


@pytest.mark.parametrize("transposed", [False, True])
def test_fold_batchnorm_scales_the_output_channels(transposed):
    torch.manual_seed(0)
    conv = (nn.ConvTranspose2d(3, 5, 4, 2, 1, bias=False) if transposed else nn.Conv2d(3, 5, 3, padding=1))
    bn = nn.BatchNorm2d(5).eval()
    bn.running_mean.uniform_(-1, 1)
    bn.running_var.uniform_(0.5, 2)
    bn.weight.data.uniform_(-2, 2)
    bn.bias.data.uniform_(-1, 1)
    x = torch.randn(2, 3, 8, 8)
    with torch.no_grad():
        torch.testing.assert_close(fold_batchnorm(conv, bn)(x), bn(conv(x)), rtol=1e-5, atol=1e-5)


def test_grasp_network_fuses_on_the_fast_path_only():
    model = trained_looking("cegrnet")
    config = ModelConfig("cegrnet")
    x = torch.rand(1, 4, 64, 64, generator=torch.Generator().manual_seed(3)) * 2 - 1
    reference = GraspNetwork(model, config, precision="fp32")
    assert not reference.fused and reference.model is model
    assert GraspNetwork(trained_looking("cegrnet"), config, precision="fast").fused
    assert not GraspNetwork(trained_looking("cegrnet"), config, precision="fast", fused=False).fused
    for convolution in ("direct", "fft"):
        fused = GraspNetwork(trained_looking("cegrnet"), config, precision="fp32", convolution=convolution, fused=True)
        a, b = reference.forward(x), fused.forward(x)
        for key in a:
            assert np.abs(a[key] - b[key]).max() < 1e-4 * np.abs(a[key]).max(), (convolution, key)


def test_evaluate_on_the_fused_fast_path_reports_the_trained_network(tiny_dataset, tmp_path):
    """evaluate's parameter count and exchange report describe the weights, fused or not."""
    config = ModelConfig("cegrnet", channels=8)
    torch.manual_seed(0)
    model = build_model(config)
    weights = tmp_path / "w.pt"
    save_weights(weights, model, config)
    for precision in ("fp32", "fast"):
        out = tmp_path / f"{precision}.json"
        assert evaluate.main(["--weights", str(weights), "--data", str(tiny_dataset), "--split", "all",
                              "--precision", precision, "--timing-images", "1", "--json", str(out), "--quiet"]) == 0
        entry = json.loads(out.read_text())["results"][0]
        assert entry["fused"] is (precision == "fast")
        assert entry["parameters"] == count_parameters(model)
        assert entry["exchange"] == model.exchange_report()
        assert (", fused" in evaluate.table([entry])) is (precision == "fast")


def _is_bf16(t: torch.Tensor) -> bool:
    return torch.equal(t, t.to(torch.bfloat16).float())


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_fused_biases_are_bf16_numbers_where_nothing_else_sets_the_scale(name, monkeypatch):
    """make_biases_bf16: every folded bias enters a bf16 convolution exactly, except the residual blocks' second
    convolutions (their sums keep the encoder's factors) and the fp32 heads."""
    def checked_biases(fused):
        exempt = {id(block.body[2]) for block in fused.decoder.residual} | {id(fused.decoder.heads.conv)}
        return [m.bias.detach() for m in fused.modules()
                if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d)) and id(m) not in exempt]

    biases = checked_biases(fuse_for_inference(trained_looking(name)))
    assert len(biases) == (2 + 4 if name.startswith("cegrnet") else 3) + 5 + 3  # encoder, residual firsts, decoder
    assert all(_is_bf16(b) for b in biases)
    monkeypatch.setattr(inference_fusion, "make_biases_bf16", lambda fused: None)
    assert not all(_is_bf16(b) for b in checked_biases(fuse_for_inference(trained_looking(name))))
