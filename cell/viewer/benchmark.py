"""Benchmark the browser view: what one view frame costs the simulation loop.

    python -m cell.viewer.benchmark [--objects 20] [--frames 300] [--browser]

With N objects on a moving belt and the arm moving every frame (so that every handle has to be sent),
it times per frame (medians and p90, ms, wall clock in the loop's thread):
- scene: reading the poses from MuJoCo and updating the batched handles (the per-frame cost; the issue's
  target is at most 5 ms with 20 objects);
- stats: the stats text;
- camera: rendering, composing and sending the camera images (done a few times a second, not per frame).
`--browser` connects headless Chromium (if installed) while timing, so the figures include serving it.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

import cell  # noqa: F401  (sets MUJOCO_GL before mujoco loads)
import mujoco
import numpy as np

from cell.api import build_episode
from cell.cli import user_errors
from cell.config import CellConfig
from cell.episode import EpisodeConfig
from cell.world import OBSERVE_Q_RAD
from perception.output_paths import writable_file


def _stats(ms: list[float]) -> dict:
    return {"median_ms": float(np.median(ms)), "p90_ms": float(np.percentile(ms, 90)), "frames": len(ms)}


def run_benchmark(*, n_objects: int = 20, frames: int = 300, seed: int = 0, browser: bool = False) -> dict:
    from cell.viewer.episode_view import EpisodeView
    from cell.viewer.server import CellView

    cfg = CellConfig(seed=seed)
    cfg.spawner.pool_per_category = max(cfg.spawner.pool_per_category, -(-n_objects // 13) + 1)
    cfg.validate()
    episode = build_episode(cfg, EpisodeConfig(planner="oracle", objects=None, duration_s=1e9))
    c = episode.cell
    placed = c.spawner.populate(c.model, c.data, n_objects, (c.layout.start_x_m + 0.05, c.layout.end_x_m - 0.05))
    c.settle(0.5)
    view = EpisodeView(episode)
    server_view = CellView(port=0)
    server_view.add_panels(image_size_px=(320, 240))
    server_view.set_geometry(view.geometry)
    page = None
    pw = None
    if browser and shutil.which("chromium"):
        from playwright.sync_api import sync_playwright

        pw = sync_playwright().start()
        b = pw.chromium.launch(executable_path=shutil.which("chromium"),
                               args=["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"])
        page = b.new_page(viewport={"width": 1280, "height": 800})
        page.goto(server_view.url)
        deadline = time.time() + 60
        while server_view.clients() == 0 and time.time() < deadline:
            time.sleep(0.1)
    arm = [c.model.joint(n).qposadr[0] for n in c.robot.arm_joints]
    scene_ms, stats_ms, camera_ms = [], [], []
    try:
        for i in range(frames):
            for _ in range(20):  # 40 ms of physics between frames: the belt carries the objects on
                mujoco.mj_step(c.model, c.data)
            c.data.qpos[arm] = OBSERVE_Q_RAD + 0.3 * np.sin(0.05 * i + np.arange(6))
            mujoco.mj_kinematics(c.model, c.data)
            t0 = time.perf_counter()
            server_view.show_poses(view.poses())
            t1 = time.perf_counter()
            server_view.show_stats(view.stats(status="running"), [])
            t2 = time.perf_counter()
            scene_ms.append((t1 - t0) * 1e3)
            stats_ms.append((t2 - t1) * 1e3)
            if i % 10 == 0:
                t3 = time.perf_counter()
                view.update_images(force=True)
                server_view.show_images(view.images)
                camera_ms.append((time.perf_counter() - t3) * 1e3)
        moving = len(c.pool.active_slots())
    finally:
        if pw is not None:
            pw.stop()
        server_view.close()
        view.close()
        c.close()
    return {"objects": len(placed), "objects_in_cell_at_end": moving, "browser_connected": page is not None,
            "scene": _stats(scene_ms), "stats": _stats(stats_ms), "camera_images": _stats(camera_ms)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cell.viewer.benchmark", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--objects", type=int, default=20, help="objects on the belt (default %(default)s)")
    parser.add_argument("--frames", type=int, default=300, help="view frames to time (default %(default)s)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--browser", action="store_true", help="connect headless Chromium while timing")
    parser.add_argument("--json", type=writable_file, default=None, metavar="PATH",
                        help="also write the figures as JSON")
    args = parser.parse_args(argv)
    if args.objects < 0 or args.frames < 10:
        parser.error("need --objects >= 0 and --frames >= 10")
    with user_errors():
        r = run_benchmark(n_objects=args.objects, frames=args.frames, seed=args.seed, browser=args.browser)
    print(f"viewer, {r['objects']} objects on a moving belt, arm moving, browser "
          f"{'connected' if r['browser_connected'] else 'not connected'}:")
    print(f"  scene update per frame: median {r['scene']['median_ms']:.2f} ms, p90 {r['scene']['p90_ms']:.2f} ms "
          f"(target <= 5 ms)")
    print(f"  stats text per frame: median {r['stats']['median_ms']:.2f} ms")
    print(f"  camera images per refresh (a few a second): median {r['camera_images']['median_ms']:.1f} ms")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(r, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
