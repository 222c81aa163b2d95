"""Inference API: RGB-D images in, grasp maps and decoded grasps out.

    net = GraspNetwork.load("perception/weights/cegrnet.pt")
    result = net.predict(rgb, depth_m)                 # any size; square crop about the image centre
    for g in result.grasps(intrinsics=K):             # camera-image pixels, widths in metres
        print(g.rectangle.center_uv_px, g.rectangle.theta_rad, g.width_m, g.rectangle.category)

The input goes through `perception.network_input.prepare_network_input`, the function the training
dataset uses, so inference sees exactly what training saw. Default crop: the shorter image side about
the image centre (the training default); a detection box can give its own centre and crop size.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from perception import fast_path
from perception.camera_geometry import CameraIntrinsics
from perception.grasp_decoding import (DEFAULT_RANKING, MIN_DISTANCE_PX, QUALITY_THRESHOLD, PredictedMaps, decode_grasps,
                                       postprocess)
from perception.grasp_rectangle import GraspRectangle
from perception.image_crop import CropTransform
from perception.models import ModelConfig, count_parameters
from perception.models.inference_fusion import fuse_for_inference
from perception.network_input import prepare_network_input
from perception.test_time_views import average_views, stack_views, views_for
from perception.weights_io import load_weights

#: Half side of the window whose median valid depth gives a grasp's depth, camera px.
DEPTH_WINDOW_HALF_PX = 3


@dataclass(frozen=True)
class ImageGrasp:
    """A decoded grasp in camera-image pixels; depth_m (z, metres) and width_m when the depth is known."""

    rectangle: GraspRectangle
    depth_m: float | None
    width_m: float | None


def median_depth_m(depth_m: np.ndarray, u: float, v: float, half_px: int = DEPTH_WINDOW_HALF_PX) -> float | None:
    """Median of the valid (finite, > 0) depths in a (2 half + 1)^2 window about (u, v); None if none."""
    h, w = depth_m.shape
    ui, vi = int(round(u)), int(round(v))
    win = depth_m[max(vi - half_px, 0):min(vi + half_px + 1, h), max(ui - half_px, 0):min(ui + half_px + 1, w)]
    valid = win[np.isfinite(win) & (win > 0)]
    return float(np.median(valid)) if valid.size else None


@dataclass(frozen=True)
class Prediction:
    """Maps of one image in network-input pixels, the crop transform, and the camera depth it came from."""

    maps: PredictedMaps
    transform: CropTransform
    depth_m: np.ndarray

    def grasps(self, *, intrinsics: CameraIntrinsics | None = None, max_grasps: int = 5,
               min_distance_px: int = MIN_DISTANCE_PX, threshold: float = QUALITY_THRESHOLD,
               mask: np.ndarray | None = None, ranking: str = DEFAULT_RANKING) -> list[ImageGrasp]:
        """Decoded grasps, best first by `ranking` (`perception.grasp_decoding.RANKINGS`), in camera pixels;
        width_m from the depth and fx when `intrinsics` is given.

        `mask` (bool, network-input pixels) limits where grasp centres may be.
        """
        out = []
        for rect in decode_grasps(self.maps, max_grasps=max_grasps, min_distance_px=min_distance_px,
                                  threshold=threshold, mask=mask, ranking=ranking):
            cam = self.transform.rectangle_to_original(rect)
            z = median_depth_m(self.depth_m, *cam.center_uv_px)
            width_m = cam.width_px * z / intrinsics.fx_px if (intrinsics is not None and z is not None) else None
            out.append(ImageGrasp(cam, z, width_m))
        return out


class GraspNetwork:
    """A trained grasp network ready for inference on the chosen precision ("auto", "fast" or "fp32").

    `device` is where the model already is or is moved to (the CPU unless a training run on a GPU
    validates with it); inputs go there and the maps come back to the CPU as numpy. `views` (1, 2, 4 or 8)
    averages the maps over that many turned and mirrored copies of each input (`perception.test_time_views`;
    1, the default, is the single pass of the paper; n views cost n passes). `convolution` ("auto", "direct"
    or "fft", `fast_path.CONVOLUTIONS`) is how the large-kernel layers are computed; "auto" takes FFT in fp32 on the CPU.
    `fused` runs an inference-only copy with the BatchNorms folded into the convolutions and the heads merged
    (`perception.models.inference_fusion`; the same maps up to rounding); None, the default, fuses on the fast
    path and keeps fp32 eager as it is, the reference. Unfused, the model is changed in place (channels_last,
    and its FFT layers), so a training run can validate the network it trains.
    """

    def __init__(self, model: torch.nn.Module, config: ModelConfig, *, precision: str = "auto",
                 device: torch.device | str = "cpu", views: int = 1, convolution: str = "auto",
                 fused: bool | None = None):
        self.config = config
        self.views = views_for(views)
        self.device = fast_path.resolve_device(device)
        self.precision = fast_path.resolve_precision(precision, self.device)
        self.convolution = fast_path.resolve_convolution(convolution, self.precision, self.device)
        self.fused = self.precision == "fast" if fused is None else bool(fused)
        model = model.eval().to(self.device)
        self.parameter_count = count_parameters(model)  # of the network as trained (fusing changes the layers)
        if self.fused:
            model = fuse_for_inference(model)
        self.model = fast_path.prepare_model(model, self.convolution)

    @classmethod
    def load(cls, path: str | Path, *, precision: str = "auto", expect: str | None = None,
             views: int = 1, convolution: str = "auto", fused: bool | None = None) -> "GraspNetwork":
        model, config, _ = load_weights(path, expect=expect)
        return cls(model, config, precision=precision, views=views, convolution=convolution, fused=fused)

    @torch.inference_mode()
    def forward(self, x: torch.Tensor) -> dict[str, np.ndarray]:
        """Raw output maps (float32 numpy, (B, C, S, S)) of a batch of network inputs (B, 4, S, S)."""
        x = x.to(self.device)
        if len(self.views) > 1:
            x = stack_views(x, self.views)
        with fast_path.autocast(self.precision, self.device):
            out = self.model(fast_path.prepare_input(x))
        if len(self.views) > 1:
            out = average_views(out, self.views)
        return {k: v.float().contiguous().cpu().numpy() for k, v in out.items()}

    def predict(self, rgb: np.ndarray, depth_m: np.ndarray, *, center_uv: tuple[float, float] | None = None,
                crop_px: int | None = None) -> Prediction:
        """Maps for one aligned RGB (uint8 (H, W, 3)) and depth (m, (H, W)) image pair."""
        rgb = np.asarray(rgb)
        depth_m = np.asarray(depth_m, dtype=np.float32)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ValueError(f"rgb must be uint8 (H, W, 3), got {rgb.dtype} {rgb.shape}")
        if depth_m.shape != rgb.shape[:2]:
            raise ValueError(f"depth {depth_m.shape} is not aligned with rgb {rgb.shape[:2]}")
        if center_uv is not None and not np.all(np.isfinite(center_uv)):
            raise ValueError(f"center_uv must be finite pixel coordinates (u, v), got {center_uv}")
        h, w = depth_m.shape
        center = center_uv if center_uv is not None else ((w - 1) / 2.0, (h - 1) / 2.0)
        crop = crop_px if crop_px is not None else min(h, w)
        net = prepare_network_input(rgb, depth_m, center_uv=center, crop_px=crop, out_px=self.config.input_px)
        x = torch.from_numpy(np.concatenate([net.rgb, net.depth], axis=0)[None].copy())
        raw = self.forward(x)
        return Prediction(postprocess(raw, index=0), net.transform, depth_m)
