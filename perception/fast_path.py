"""The CPU fast path: bfloat16 autocast with channels_last tensors, and a clean fp32 fallback (also
channels_last).

On CPUs with AVX-512 bf16 / AMX the fast path is several times faster than fp32 (REFERENCE.md section 7).
Elsewhere, AVX-512 CPUs without bf16 included (oneDNN emulates bf16 there, slower than fp32),
`resolve_precision("auto")` picks fp32.

Training may also run on a CUDA GPU (`resolve_device`); there "fast" is bf16 autocast on the GPU and
"auto" picks it when the GPU supports bf16. Inference in the cell stays on the CPU.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
from pathlib import Path

import torch

from perception.fft_convolution import use_fft_convolution

PRECISIONS = ("auto", "fast", "fp32")
DEVICES = ("cpu", "cuda", "auto")
#: How the large-kernel layers are computed: "direct" convolution, "fft" (`perception.fft_convolution`, the
#: same fp32 result with far less arithmetic), or "auto" (fft in fp32 on the CPU, else direct).
CONVOLUTIONS = ("auto", "direct", "fft")
#: glibc's mallopt parameters (malloc.h).
_M_TRIM_THRESHOLD, _M_MMAP_MAX = -1, -4
_freed_memory_kept = False


#: /proc/cpuinfo flags of CPUs that run bfloat16 arithmetic in hardware (x86: AVX-512 bf16, AMX; Arm: BF16).
NATIVE_BF16_FLAGS = ("avx512_bf16", "amx_bf16", "bf16")


def bf16_supported(cpuinfo_text: str | None = None) -> bool:
    """True when this CPU runs bfloat16 in hardware (AVX-512 bf16, AMX or Arm BF16), from /proc/cpuinfo's
    flags (or `cpuinfo_text`).

    oneDNN also "supports" bf16 on any AVX-512 CPU by emulating it, but there the fast path is several times
    slower than fp32 (measured on an AVX-512 Xeon without bf16), so that does not count.
    """
    if cpuinfo_text is None:
        try:
            cpuinfo_text = Path("/proc/cpuinfo").read_text()
        except OSError:
            return False  # not Linux: fp32
    flags: set[str] = set()
    for line in cpuinfo_text.splitlines():
        key, _, value = line.partition(":")
        if key.strip().lower() in ("flags", "features"):
            flags.update(value.split())
    return any(flag in flags for flag in NATIVE_BF16_FLAGS)


def resolve_device(name: str | torch.device = "cpu") -> torch.device:
    """The torch device for "cpu", "cuda", "cuda:N" or "auto" (CUDA when there is a GPU, else the CPU).

    Raises ValueError for an unknown name and RuntimeError when CUDA is asked for but not available.
    """
    if isinstance(name, torch.device):
        name = str(name)
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name != "cpu" and not (name == "cuda" or (name.startswith("cuda:") and name[5:].isdigit())):
        raise ValueError(f"device must be one of {', '.join(DEVICES)} or cuda:N, got {name!r}")
    device = torch.device(name)
    if device.type == "cuda":
        if not torch.cuda.is_available():
            raise RuntimeError(f"device {name!r}: this torch build or machine has no CUDA GPU "
                               f"(torch {torch.__version__}, CUDA build: {torch.version.cuda is not None})")
        if device.index is not None and device.index >= torch.cuda.device_count():
            raise RuntimeError(f"device {name!r}: only {torch.cuda.device_count()} CUDA device(s) here")
    return device


def device_argument(text: str) -> torch.device:
    """`resolve_device` as an argparse `type`: a bad or missing device becomes a usage error."""
    try:
        return resolve_device(text)
    except (ValueError, RuntimeError) as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def resolve_precision(precision: str, device: torch.device | str = "cpu") -> str:
    """"fast" or "fp32" for a requested precision ("auto" picks fast when the device computes bf16 natively)."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    if precision == "auto":
        if torch.device(device).type == "cuda":
            return "fast" if torch.cuda.is_bf16_supported() else "fp32"
        return "fast" if bf16_supported() else "fp32"
    return precision


def resolve_convolution(convolution: str, precision: str, device: torch.device | str = "cpu") -> str:
    """"direct" or "fft" for a requested convolution mode, given the resolved precision ("fast" or "fp32").

    "auto" picks fft in fp32 on the CPU. On the bf16 fast path and on a GPU it picks direct: the FFT layers
    compute in fp32, and whether they beat a bf16 convolution in hardware, or cuDNN, has not been measured.
    """
    if convolution not in CONVOLUTIONS:
        raise ValueError(f"convolution must be one of {', '.join(CONVOLUTIONS)}, got {convolution!r}")
    if convolution == "auto":
        return "fft" if precision == "fp32" and torch.device(device).type == "cpu" else "direct"
    return convolution


def prepare_model(model: torch.nn.Module, convolution: str = "direct") -> torch.nn.Module:
    """The model in channels_last memory format, for either precision (weights stay fp32), with its
    large-kernel layers computed by FFT when `convolution` is "fft" (`perception.fft_convolution`) and by the
    direct convolution when it is "direct" (layers switched to FFT before are switched back). In place.

    channels_last speeds up fp32 too: on an AVX-512 CPU without bf16, CE-GR-NET took 268 ms instead of
    364 ms (`python -m perception.benchmark`) and the detector's network 33.8 ms instead of 43.5 ms
    (batch 1, 2 threads, 2026-12-18).
    """
    if convolution not in ("direct", "fft"):
        raise ValueError(f"convolution must be 'direct' or 'fft' here (resolve 'auto' first), got {convolution!r}")
    use_fft_convolution(model, enabled=convolution == "fft")
    return model.to(memory_format=torch.channels_last)


def keep_freed_memory() -> bool:
    """Let glibc's malloc serve every block from its heap and keep freed blocks there for reuse, instead of
    mapping large blocks fresh and returning them to the OS when freed.

    By default many of a pass's tensors (from a few MiB up) are mapped and unmapped again, so each pass or
    training step faults that memory back in page by page: between about 100 and 7000 page faults per CE-GR-NET
    pass at 224 x 224 on the fast path (depending on where glibc's moving threshold settles in the process), and
    about 80,000-107,000 per training step of 8 (measured); with this, almost none. The process then holds on
    to its peak memory.
    Process-wide and idempotent; the inference and training commands and the cell's network planners call it.
    True where it took effect (glibc), False elsewhere (a no-op).
    """
    global _freed_memory_kept
    if not _freed_memory_kept:
        try:
            mallopt = ctypes.CDLL(None).mallopt  # the running process's C library
        except (OSError, AttributeError):
            return False
        mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
        _freed_memory_kept = mallopt(_M_MMAP_MAX, 0) == 1 and mallopt(_M_TRIM_THRESHOLD, 2**31 - 1) == 1
    return _freed_memory_kept


def prepare_input(x: torch.Tensor) -> torch.Tensor:
    """A network input batch (B, C, H, W) in the memory format `prepare_model` gives the model."""
    return x.contiguous(memory_format=torch.channels_last)


def autocast(precision: str, device: torch.device | str = "cpu") -> contextlib.AbstractContextManager:
    """bf16 autocast on `device` (CPU or CUDA) for "fast", a no-op for "fp32"."""
    if precision == "fast":
        return torch.autocast(torch.device(device).type, dtype=torch.bfloat16)
    return contextlib.nullcontext()
