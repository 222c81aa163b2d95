"""The FFT form of the large-kernel layers: the direct convolution's result and gradients, and the switch."""

import copy

import pytest
import torch
from torch import nn

from perception import fast_path
from perception.fft_convolution import (FFTConv2d, FFTConvTranspose2d, fft_eligible, use_fft_convolution)
from perception.grasp_network import GraspNetwork
from perception.models import ModelConfig, build_model

#: (layer, input shape): the grasp networks' 9x9 layers, and odd sizes, even kernels and padding beyond k/2.
LAYERS = [
    (lambda: nn.ConvTranspose2d(32, 32, 9, 1, 4), (2, 32, 64, 64)),
    (lambda: nn.Conv2d(16, 32, 9, 1, 4, bias=False), (1, 16, 70, 58)),
    (lambda: nn.Conv2d(16, 7, 7, 1, 2), (2, 16, 50, 37)),
    (lambda: nn.ConvTranspose2d(20, 6, 8, 1, 0), (1, 20, 33, 61)),
    (lambda: nn.Conv2d(16, 6, 8, 1, 7), (1, 16, 20, 21)),
]


@pytest.mark.parametrize("make_layer, shape", LAYERS)
def test_the_fft_form_gives_the_direct_convolution_and_its_gradients(make_layer, shape):
    torch.manual_seed(0)
    direct = make_layer()
    fft = copy.deepcopy(direct)
    assert use_fft_convolution(fft) == [""]
    x = torch.randn(*shape, requires_grad=True)
    y_direct = direct(x)
    grad_out = torch.randn_like(y_direct)
    y_direct.backward(grad_out)
    grad_x, grad_w = x.grad.clone(), direct.weight.grad.clone()
    x.grad = None
    y_fft = fft(x)
    y_fft.backward(grad_out)
    assert y_fft.shape == y_direct.shape

    def relative(a, b):
        return float((a - b).detach().abs().max() / b.detach().abs().max())
    assert relative(y_fft, y_direct) < 1e-5
    assert relative(x.grad, grad_x) < 1e-5
    assert relative(fft.weight.grad, grad_w) < 1e-4
    if direct.bias is not None:
        assert relative(fft.bias.grad, direct.bias.grad) < 1e-5


def test_a_changed_kernel_is_not_served_from_the_inference_cache():
    torch.manual_seed(0)
    layer = nn.ConvTranspose2d(8, 8, 9, 1, 4)
    use_fft_convolution(layer)
    x = torch.randn(1, 8, 40, 40)
    for _ in range(2):  # the second pass changes the weights after the first has cached their spectrum
        with torch.inference_mode():
            y = layer(x)
        expected = nn.functional.conv_transpose2d(x, layer.weight.detach(), layer.bias.detach(), 1, 4)
        assert torch.allclose(y, expected, atol=1e-4)
        with torch.no_grad():
            layer.weight.mul_(-2.0)


def test_only_stride_one_square_large_kernels_are_switched_and_the_switch_goes_back():
    assert fft_eligible(nn.Conv2d(32, 8, 9, padding=4))
    assert not fft_eligible(nn.Conv2d(3, 8, 9, padding=4))  # few input channels: direct (MIN_IN_CHANNELS)
    assert fft_eligible(nn.Conv2d(3, 8, 9, padding=4), min_in_channels=1)
    assert not fft_eligible(nn.Conv2d(32, 8, 3, padding=1))  # small kernel: direct
    assert not fft_eligible(nn.Conv2d(32, 8, 9, stride=2, padding=4))
    assert not fft_eligible(nn.Conv2d(32, 8, 9, padding=4, groups=2))
    assert not fft_eligible(nn.Conv2d(32, 8, 9, padding=4, dilation=2))
    assert not fft_eligible(nn.Conv2d(32, 8, 9, padding=4, padding_mode="reflect"))
    assert not fft_eligible(nn.Conv2d(32, 8, (9, 7), padding=4))
    assert not fft_eligible(nn.ConvTranspose2d(32, 8, 9, stride=2, padding=4, output_padding=1))

    model = build_model(ModelConfig("cegrnet"))
    keys = list(model.state_dict())
    assert use_fft_convolution(model) == ["decoder.up.6"]  # the stems have 3 and 1 input channels
    switched = use_fft_convolution(model, min_in_channels=1)
    assert switched == ["rgb_stem.0", "depth_stem.0"]  # decoder.up.6 is switched already
    switched = ["rgb_stem.0", "depth_stem.0", "decoder.up.6"]
    assert isinstance(model.decoder.up[6], FFTConvTranspose2d) and isinstance(model.rgb_stem[0], FFTConv2d)
    assert list(model.state_dict()) == keys  # weights save and load as before
    assert use_fft_convolution(model, enabled=False) == switched
    assert type(model.decoder.up[6]) is nn.ConvTranspose2d and type(model.rgb_stem[0]) is nn.Conv2d


def test_the_grasp_network_takes_fft_in_fp32_by_default_with_the_same_maps():
    torch.manual_seed(0)
    model = build_model(ModelConfig("cegrnet")).eval()
    x = torch.rand(1, 4, 224, 224) * 2 - 1
    direct = GraspNetwork(copy.deepcopy(model), ModelConfig("cegrnet"), precision="fp32", convolution="direct")
    auto = GraspNetwork(copy.deepcopy(model), ModelConfig("cegrnet"), precision="fp32")
    assert direct.convolution == "direct" and auto.convolution == "fft"
    assert isinstance(auto.model.decoder.up[6], FFTConvTranspose2d)
    a, b = direct.forward(x), auto.forward(x)
    for name in a:
        assert abs(a[name] - b[name]).max() <= 1e-4 * max(1.0, abs(a[name]).max()), name
    assert fast_path.resolve_convolution("auto", "fast") == "direct"
    assert fast_path.resolve_convolution("auto", "fp32", "cuda") == "direct"
    with pytest.raises(ValueError, match="convolution"):
        fast_path.resolve_convolution("winograd", "fp32")
