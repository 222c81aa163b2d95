"""The CPU fast path: bfloat16 autocast with channels_last tensors, and a clean fp32 fallback.

On CPUs with AVX-512 bf16 / AMX (this machine) the fast path is about 6x faster than fp32 eager
(REFERENCE.md section 7). Elsewhere `resolve_precision("auto")` picks fp32.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import torch

PRECISIONS = ("auto", "fast", "fp32")


def bf16_supported() -> bool:
    """True when this CPU runs bfloat16 convolutions natively (oneDNN bf16, AVX-512 bf16 or AMX)."""
    try:
        if torch.ops.mkldnn._is_mkldnn_bf16_supported():
            return True
    except (AttributeError, RuntimeError):
        pass
    try:
        flags = Path("/proc/cpuinfo").read_text()
    except OSError:
        return False
    return "avx512_bf16" in flags or "amx_bf16" in flags


def resolve_precision(precision: str) -> str:
    """"fast" or "fp32" for a requested precision ("auto" picks fast when the CPU supports bf16)."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    if precision == "auto":
        return "fast" if bf16_supported() else "fp32"
    return precision


def prepare_model(model: torch.nn.Module, precision: str) -> torch.nn.Module:
    """The model in the memory format of `precision` ("fast": channels_last; weights stay fp32)."""
    if precision == "fast":
        return model.to(memory_format=torch.channels_last)
    return model.to(memory_format=torch.contiguous_format)


def prepare_input(x: torch.Tensor, precision: str) -> torch.Tensor:
    return x.contiguous(memory_format=torch.channels_last) if precision == "fast" else x.contiguous()


def autocast(precision: str) -> contextlib.AbstractContextManager:
    """bf16 autocast for "fast", a no-op for "fp32"."""
    if precision == "fast":
        return torch.autocast("cpu", dtype=torch.bfloat16)
    return contextlib.nullcontext()
