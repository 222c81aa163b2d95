"""The browser view: a viser server on 127.0.0.1 with the cell's scene, markers and panels.

Everything lives on the server (no per-browser state), so any number of browsers may connect, leave
and come back: viser replays the current scene to a new one. `CellView` only draws; the session that
owns it (live episode or replay) decides what and when.
"""

from __future__ import annotations

import errno
import socket

import viser

from cell.exceptions import CellError
from cell.viewer.markers import Markers
from cell.viewer.overlays import CameraImages
from cell.viewer.panels import Panels
from cell.viewer.pick_view import PickView
from cell.viewer.scene_geometry import InstancePoses, SceneGeometry
from cell.viewer.scene_mirror import SceneMirror
from cell.viewer.stats import RunStats

HOST = "127.0.0.1"
DEFAULT_PORT = 8080
CAMERA_POSITION_M = (1.35, -1.75, 1.9)
CAMERA_LOOK_AT_M = (0.0, -0.25, 0.75)


def check_port_free(host: str, port: int) -> None:
    """Raise CellError if `port` on `host` cannot be listened on (port 0: any free port)."""
    if not 0 <= port <= 65535:
        raise CellError(f"--port {port} is not a TCP port (0 to 65535)")
    if port == 0:
        return
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise CellError(f"port {port} is in use (another viewer?); choose another with --port") from None
            raise CellError(f"cannot listen on {host}:{port}: {exc.strerror}") from None


class CellView:
    """Start with `CellView(port=...)`, then `set_geometry`, then `show_*` as often as wanted."""

    def __init__(self, *, port: int = DEFAULT_PORT, label: str = "waste-sorting cell"):
        check_port_free(HOST, port)
        self.server = viser.ViserServer(host=HOST, port=port, label=label, verbose=False)
        if port != 0 and self.server.get_port() != port:  # viser moves on to the next port when one is taken
            self.server.stop()
            raise CellError(f"port {port} is in use (another viewer?); choose another with --port")
        self.port = self.server.get_port()
        self.server.scene.set_up_direction("+z")
        self.server.initial_camera.position = CAMERA_POSITION_M
        self.server.initial_camera.look_at = CAMERA_LOOK_AT_M
        self.server.gui.configure_theme(control_width="large", show_share_button=False)
        self._mirror: SceneMirror | None = None
        self._markers: Markers | None = None
        self.panels: Panels | None = None

    @property
    def url(self) -> str:
        return f"http://{HOST}:{self.port}/"

    def add_panels(self, *, image_size_px: tuple[int, int]) -> None:
        """The stats and camera panels (below whatever controls were added before)."""
        self.panels = Panels(self.server.gui, image_size_px=image_size_px)

    def set_geometry(self, geometry: SceneGeometry) -> None:
        """Draw a (new) cell: replaces the scene of a previous one."""
        if self._mirror is not None:
            self._mirror.remove()
            self._markers.remove()
        self._mirror = SceneMirror(self.server, geometry)
        self._markers = Markers(self.server, geometry)

    def show_poses(self, poses: InstancePoses) -> None:
        self._mirror.update(poses)

    def show_pick(self, pick: PickView | None) -> None:
        self._markers.show_pick(pick)

    def show_stats(self, stats: RunStats, history: list[RunStats]) -> None:
        self.panels.show_stats(stats, history)

    def show_images(self, images: CameraImages) -> None:
        self.panels.show_images(images)
        self._markers.show_camera_image(images.rgb)

    def clients(self) -> int:
        return len(self.server.get_clients())

    def close(self) -> None:
        self.server.stop()
