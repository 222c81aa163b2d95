"""Large-kernel convolutions computed by tiled FFT: the same fp32 result as the direct convolution, with far
less arithmetic.

The grasp networks' last layer is a 9x9 transposed convolution, 32 to 32 channels, at the full 224x224
resolution: 8.3 of CE-GR-NET's 23.0 GFLOP per pass (their 9x9 stems, with 1 to 4 input channels, stay direct:
see `MIN_IN_CHANNELS`). Done as a product of spectra, it takes a small fraction of that arithmetic.
The input is cut into overlapping tiles of `TILE_PX` pixels (overlap-save); each tile's 2-D real FFT is
multiplied by the kernel's spectrum, channel by channel, as one batched matmul per frequency, and the inverse
FFT gives `TILE_PX - k + 1` valid output pixels per side. The result differs from the direct one by float
rounding only (about 1e-6 of its magnitude), and autograd runs through it, so training may use it too.

`use_fft_convolution(model)` switches a model's eligible layers over in place (and back, with `enabled=False`):
the parameters and the state dict stay as they are, so weights load and save the same way.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

#: FFT tile side in pixels: 64 gives 56 valid pixels per side for a 9x9 kernel, four tiles across 224 px.
TILE_PX = 64

#: Smallest kernel side switched to FFT by default: below it the direct convolution is cheap enough.
MIN_KERNEL_PX = 7

#: Fewest input channels switched to FFT by default. With few of them the direct cost (C_in C_out k^2 per
#: pixel) is small against the C_out inverse FFTs: the networks' 9x9 stems (1, 3 or 4 channels in) took longer
#: by FFT (CE-GR-NET 362.7 against 344.4 ms a pass with the last layer alone by FFT, on a 2-core AVX2 CPU).
MIN_IN_CHANNELS = 16


def kernel_spectrum(kernel: torch.Tensor, tile_px: int = TILE_PX) -> torch.Tensor:
    """The real-FFT spectrum of a convolution kernel (C_in, C_out, k, k), as the real matrices
    (tile, tile // 2 + 1, 2 C_in, 2 C_out) that `fft_convolve` multiplies the tiles' spectra by."""
    return _as_real_block(torch.fft.rfft2(kernel, s=(tile_px, tile_px)).permute(2, 3, 0, 1))


def fft_convolve(x: torch.Tensor, spectrum: torch.Tensor, kernel_px: int, pad_before_px: int,
                 out_hw: tuple[int, int], tile_px: int = TILE_PX) -> torch.Tensor:
    """The true (flipped-kernel) convolution of x (B, C_in, H, W), zero-padded by `pad_before_px` on the top
    and left, with the kernel whose `kernel_spectrum` is given; output (B, C_out, *out_hw) in fp32."""
    b, c_in, _, w = x.shape
    h_out, w_out = out_hw
    step = tile_px - kernel_px + 1
    tiles_h, tiles_w = -(-h_out // step), -(-w_out // step)
    # Overlap-save: tile i covers padded rows [i * step, i * step + tile_px); its last `step` rows are valid.
    pad_bottom = tiles_h * step + kernel_px - 1 - x.shape[2] - pad_before_px
    pad_right = tiles_w * step + kernel_px - 1 - w - pad_before_px
    x = F.pad(x.float(), (pad_before_px, pad_right, pad_before_px, pad_bottom))
    tiles = x.unfold(2, tile_px, step).unfold(3, tile_px, step)  # (B, C_in, th, tw, tile, tile)
    tiles = tiles.permute(0, 2, 3, 1, 4, 5).reshape(b * tiles_h * tiles_w, c_in, tile_px, tile_px)
    x_f = torch.fft.rfft2(tiles).permute(2, 3, 0, 1)  # (tile, tile // 2 + 1, tiles, C_in)
    y_f = torch.matmul(_as_real_rows(x_f), spectrum)  # (tile, tile // 2 + 1, tiles, 2 C_out)
    c_out = spectrum.shape[-1] // 2
    y_f = torch.view_as_complex(y_f.unflatten(-1, (c_out, 2))).permute(2, 3, 0, 1)
    y = torch.fft.irfft2(y_f, s=(tile_px, tile_px))[..., kernel_px - 1:, kernel_px - 1:]  # (tiles, C_out, step, step)
    y = y.reshape(b, tiles_h, tiles_w, c_out, step, step).permute(0, 3, 1, 4, 2, 5)
    return y.reshape(b, c_out, tiles_h * step, tiles_w * step)[:, :, :h_out, :w_out]


def _as_real_rows(z: torch.Tensor) -> torch.Tensor:
    """(..., C) complex as (..., 2C) real, each entry's real and imaginary parts side by side."""
    return torch.view_as_real(z).flatten(-2)


def _as_real_block(k: torch.Tensor) -> torch.Tensor:
    """(..., C_in, C_out) complex as the (..., 2 C_in, 2 C_out) real matrix that multiplies `_as_real_rows`
    vectors as complex ones: (a + ib)(c + id) = (ac - bd) + i(ad + bc)."""
    re, im = k.real, k.imag
    top = torch.stack([re, im], dim=-1).flatten(-2)  # rows of real input parts: (re, im) per output
    bottom = torch.stack([-im, re], dim=-1).flatten(-2)  # rows of imaginary input parts: (-im, re)
    return torch.stack([top, bottom], dim=-2).flatten(-3, -2)


class _FFTLayer:
    """The forward pass shared by the FFT layers, with the kernel spectrum kept while the weight is unchanged
    and no gradient is needed (inference). Subclasses give the true-convolution kernel and the padding."""

    def _convolution_kernel(self) -> torch.Tensor:  # (C_in, C_out, k, k) in fp32
        raise NotImplementedError

    def _pad_before_px(self) -> int:
        raise NotImplementedError

    def _spectrum(self) -> torch.Tensor:
        weight = self.weight
        if torch.is_grad_enabled() and weight.requires_grad:
            return kernel_spectrum(self._convolution_kernel())
        key = (weight.data_ptr(), weight._version, weight.device, TILE_PX)
        cached = getattr(self, "_spectrum_cache", None)
        if cached is None or cached[0] != key:
            with torch.no_grad():
                cached = (key, kernel_spectrum(self._convolution_kernel()).contiguous())
            self._spectrum_cache = cached
        return cached[1]

    def _fft_forward(self, x: torch.Tensor) -> torch.Tensor:
        k, pad = self.kernel_size[0], self._pad_before_px()
        out_hw = (x.shape[2] + 2 * pad - k + 1, x.shape[3] + 2 * pad - k + 1)
        with torch.autocast(x.device.type, enabled=False):
            y = fft_convolve(x, self._spectrum(), k, pad, out_hw)
            return y if self.bias is None else y + self.bias.float().view(1, -1, 1, 1)


class FFTConv2d(_FFTLayer, nn.Conv2d):
    """nn.Conv2d (stride 1, square kernel, zero padding) computed by `fft_convolve`, always in fp32."""

    def _convolution_kernel(self) -> torch.Tensor:
        # Cross-correlation is convolution with the flipped kernel; (C_out, C_in) -> (C_in, C_out).
        return self.weight.float().flip(2, 3).transpose(0, 1)

    def _pad_before_px(self) -> int:
        return self.padding[0]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self._fft_forward(x)


class FFTConvTranspose2d(_FFTLayer, nn.ConvTranspose2d):
    """nn.ConvTranspose2d (stride 1, square kernel) computed by `fft_convolve`, always in fp32."""

    def _convolution_kernel(self) -> torch.Tensor:
        # y[i] = sum_u x[i + p - u] w[u]: a true convolution with the kernel as stored (C_in, C_out).
        return self.weight.float()

    def _pad_before_px(self) -> int:
        return self.kernel_size[0] - 1 - self.padding[0]

    def forward(self, x: torch.Tensor, output_size=None) -> torch.Tensor:
        return self._fft_forward(x)


def fft_eligible(module: nn.Module, min_kernel_px: int = MIN_KERNEL_PX, min_in_channels: int = MIN_IN_CHANNELS) -> bool:
    """True for a Conv2d or ConvTranspose2d that `use_fft_convolution` computes exactly (stride 1, no dilation,
    one group, zero padding, symmetric and not over k - 1) and that gains from it: a square kernel of at least
    `min_kernel_px` and at least `min_in_channels` input channels."""
    if not isinstance(module, (nn.Conv2d, nn.ConvTranspose2d)) or isinstance(module, (FFTConv2d, FFTConvTranspose2d)):
        return False
    k = module.kernel_size
    padding = module.padding
    if isinstance(padding, str) or len(set(padding)) != 1 or padding[0] > k[0] - 1:
        return False
    return (k[0] == k[1] >= min_kernel_px and module.in_channels >= min_in_channels and module.stride == (1, 1) and module.dilation == (1, 1)
            and module.groups == 1 and module.padding_mode == "zeros"
            and (isinstance(module, nn.Conv2d) or module.output_padding == (0, 0)))


def use_fft_convolution(model: nn.Module, enabled: bool = True, min_kernel_px: int = MIN_KERNEL_PX,
                        min_in_channels: int = MIN_IN_CHANNELS) -> list[str]:
    """Switch every eligible convolution of `model` (see `fft_eligible`) to its FFT form, in place, or with
    `enabled=False` every FFT layer back to the direct convolution.

    The modules keep their parameters and state-dict keys; only their forward changes. Returns the names of
    the layers switched.
    """
    switched = []
    for name, module in model.named_modules():
        if enabled and fft_eligible(module, min_kernel_px, min_in_channels):
            module.__class__ = FFTConv2d if isinstance(module, nn.Conv2d) else FFTConvTranspose2d
        elif not enabled and isinstance(module, (FFTConv2d, FFTConvTranspose2d)):
            module.__class__ = nn.Conv2d if isinstance(module, FFTConv2d) else nn.ConvTranspose2d
            module.__dict__.pop("_spectrum_cache", None)
        else:
            continue
        switched.append(name)
    return switched
