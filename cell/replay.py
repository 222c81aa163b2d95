"""Play back an episode recorded with `python -m cell.run_episode --save-states DIR` in the browser view.

    python -m cell.replay DIR [--port 8080] [--speed 1]

The same view as a live episode (the cell, the pick markers, stats, success plot and camera images) with
play / pause, a time slider to scrub and a speed choice. Ctrl+C quits.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time

from cell.cli import user_errors

VIEW_FPS = 25.0


class ReplaySession:
    """Shows a `Recording` in a `CellView`, one frame per tick, at the chosen speed."""

    def __init__(self, recording, *, port: int, speed: float = 1.0):
        from cell.viewer.controls import ReplayControls, Requests
        from cell.viewer.server import CellView

        self.recording = recording
        self.requests = Requests()
        self.view = CellView(port=port, label="waste-sorting cell (replay)")
        try:
            frame_s = 1.0 / float(recording.meta.get("rate_hz", 20.0))
            self.controls = ReplayControls(self.view.server.gui, self.requests, duration_s=recording.duration_s,
                                           frame_s=frame_s)
            first = recording.images_at(recording.duration_s)[1]
            size = (320, 240) if first is None else (first.rgb.shape[1], first.rgb.shape[0])
            self.view.add_panels(image_size_px=size)
            self.view.set_geometry(recording.geometry)
        except BaseException:
            self.view.close()
            raise
        self.speed = speed
        self.time_s = float(recording.times_s[0])
        self._shown = (None, None, None)
        self._wall = time.perf_counter()

    def seek(self, time_s: float) -> None:
        self.time_s = min(max(float(time_s), float(self.recording.times_s[0])), self.recording.duration_s)

    def show(self) -> None:
        """Draw the recording at `time_s`."""
        rec, t = self.recording, self.time_s
        i = rec.frame_index(t)
        pick_i, pick = rec.pick_at(t)
        image_i, images = rec.images_at(t)
        if i != self._shown[0]:
            self.view.show_poses(rec.poses(i))
        if pick_i != self._shown[1]:
            self.view.show_pick(pick)
        if images is not None and image_i != self._shown[2]:
            self.view.show_images(images)
        self._shown = (i, pick_i, image_i)
        stats = rec.stats_at(t)
        if stats is not None:
            if self.requests.paused:
                stats.status = "paused (replay)"
            self.view.show_stats(stats, rec.history_until(t))
        self.controls.show_time(round(t, 3))
        self.controls.show_paused(self.requests.paused)

    def tick(self) -> None:
        now = time.perf_counter()
        changes, _ = self.requests.take()
        if "speed" in changes:
            self.speed = changes["speed"]
        if "seek_s" in changes:
            self.seek(changes["seek_s"])
        elif not self.requests.paused:
            if self.time_s >= self.recording.duration_s:  # Play at the end starts over
                self.seek(0.0)
            self.seek(self.time_s + (now - self._wall) * self.speed)
            if self.time_s >= self.recording.duration_s:
                self.requests.paused = True  # hold the last frame
        self._wall = now
        self.show()
        time.sleep(max(0.0, 1.0 / VIEW_FPS - (time.perf_counter() - now)))

    def run(self, *, stop: threading.Event | None = None) -> None:
        try:
            while stop is None or not stop.is_set():
                self.tick()
        finally:
            self.view.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cell.replay", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("directory", metavar="DIR", help="a directory written by run_episode --save-states")
    parser.add_argument("--port", type=int, default=8080, help="port of the view on 127.0.0.1 (default %(default)s)")
    parser.add_argument("--speed", type=float, default=1.0, help="playback speed, 1 = real time (default %(default)s)")
    args = parser.parse_args(argv)
    if args.speed <= 0:
        parser.error("--speed must be > 0")
    with user_errors():
        from cell.viewer.recording import Recording

        recording = Recording.open(args.directory)
        session = ReplaySession(recording, port=args.port, speed=args.speed)
    meta = recording.meta
    print(f"replaying {args.directory}: {meta['planner']} planner, seed {meta['seed']}, {recording.duration_s:.1f} s "
          f"in {len(recording)} frames ({meta.get('status', 'finished')})")
    print(f"open {session.view.url} in a browser; Ctrl+C quits", flush=True)
    try:
        session.run()
    except KeyboardInterrupt:
        print("stopped", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
