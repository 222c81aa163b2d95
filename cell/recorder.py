"""Record an episode to MP4 from an overview camera (H.264 through PyAV)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from cell.exceptions import CellError

OVERVIEW_CAMERA = "overview"


def add_overview_camera(spec: mujoco.MjSpec, *, look_at_m=(0.0, -0.25, 0.75), eye_m=(1.1, -1.6, 1.75)) -> None:
    """A perspective camera that shows belt, arm and bins together."""
    eye, at = np.asarray(eye_m, float), np.asarray(look_at_m, float)
    back = (eye - at) / np.linalg.norm(eye - at)  # MuJoCo cameras look along -z
    right = np.cross([0.0, 0.0, 1.0], back)
    right /= np.linalg.norm(right)
    up = np.cross(back, right)
    spec.worldbody.add_camera(name=OVERVIEW_CAMERA, pos=eye.tolist(), xyaxes=[*right, *up], fovy=50.0)


class VideoRecorder:
    """Renders the overview camera every 1/fps simulated seconds and encodes an MP4."""

    def __init__(self, model: mujoco.MjModel, path: str | Path, *, fps: int = 20, width: int = 640, height: int = 480):
        path = Path(path)
        if path.suffix.lower() != ".mp4":
            raise CellError(f"--record wants a .mp4 path, got {str(path)!r}")
        path.parent.mkdir(parents=True, exist_ok=True)
        import av

        self.path = path
        self.fps = fps
        self._container = av.open(str(path), "w")
        codec = "libx264" if "libx264" in av.codecs_available else "mpeg4"
        self._stream = self._container.add_stream(codec, rate=fps)
        self._stream.width, self._stream.height = width, height
        self._stream.pix_fmt = "yuv420p"
        self._renderer = mujoco.Renderer(model, height=height, width=width)
        self._cam = model.camera(OVERVIEW_CAMERA).id
        self._next_s = 0.0
        self._av = av
        self.frames = 0

    def maybe_capture(self, data: mujoco.MjData) -> None:
        if data.time + 1e-9 < self._next_s:
            return
        self._next_s += 1.0 / self.fps
        self._renderer.update_scene(data, camera=self._cam)
        frame = self._av.VideoFrame.from_ndarray(self._renderer.render(), format="rgb24")
        for packet in self._stream.encode(frame):
            self._container.mux(packet)
        self.frames += 1

    def close(self) -> None:
        for packet in self._stream.encode():
            self._container.mux(packet)
        self._container.close()
        self._renderer.close()
