"""Benchmark the cell: physics, rendering, motion planning and a whole oracle episode.

    python -m cell.benchmark [--objects 10] [--steps 3000] [--json out/benchmark.json]

Prints medians (and p90) on this machine. Targets from the project's issues: mj_step under 100 us with
10 objects; RGB + depth + segmentation at 640x480 under 40 ms; IK at most 1 ms median per target;
ruckig at most 20 us per segment; an oracle episode at 0.1 m/s headless at least 5x real time and at
least 20 picks per simulated minute.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from cell.camera import OverheadCamera
from cell.cli import user_errors
from cell.waste import load_catalog
from cell.config import CellConfig
from cell.world import build_cell
from perception.output_paths import writable_file


def _time_calls(fn, repeats: int) -> np.ndarray:
    out = np.empty(repeats)
    for i in range(repeats):
        t = time.perf_counter()
        fn()
        out[i] = time.perf_counter() - t
    return out


def bench_physics(n_objects: int, steps: int, seed: int, belt_speed_mps: float, objects_dir: str | None = None) -> dict:
    cfg = CellConfig(seed=seed)
    cfg.spawner.objects_dir = objects_dir
    cell = build_cell(cfg)
    # Spread over the whole belt so that N objects fit with the default (isolated) clutter.
    placed = cell.spawner.populate(cell.model, cell.data, n_objects, (cell.layout.start_x_m + 0.05, cell.layout.end_x_m - 0.3))
    cell.settle(1.0)
    cell.set_belt_speed(belt_speed_mps)
    m, d = cell.model, cell.data
    for _ in range(100):
        mujoco.mj_step(m, d)
    chunks = []
    per = 100
    for _ in range(max(steps // per, 1)):
        t = time.perf_counter()
        for _ in range(per):
            mujoco.mj_step(m, d)
        chunks.append((time.perf_counter() - t) / per)
    chunks = np.array(chunks) * 1e6
    return {"objects": len(placed), "belt_speed_mps": belt_speed_mps, "steps": len(chunks) * per,
            "step_us_median": float(np.median(chunks)), "step_us_p90": float(np.percentile(chunks, 90)),
            "contacts": int(d.ncon), "awake_trees": int(d.ntree_awake), "trees": int(m.ntree)}


def bench_render(width: int, height: int, repeats: int, seed: int, objects_dir: str | None = None) -> dict:
    cfg = CellConfig(seed=seed)
    cfg.spawner.objects_dir = objects_dir
    cfg.camera.width_px, cfg.camera.height_px = width, height
    cell = build_cell(cfg)
    cell.populate_view(10)
    cell.settle(0.5)
    cam: OverheadCamera = cell.camera
    m, d = cell.model, cell.data
    mujoco.mj_forward(m, d)
    for _ in range(3):
        cam.capture(m, d)
    res = {"size": f"{width}x{height}"}
    for name, fn in (("rgb", lambda: cam.render_rgb(d)), ("depth", lambda: cam.render_depth(d)),
                     ("segmentation", lambda: cam.render_segmentation(d)),
                     ("rgb+depth+segmentation", lambda: cam.capture(m, d))):
        t = _time_calls(fn, repeats) * 1e3
        res[f"{name}_ms_median"] = float(np.median(t))
        res[f"{name}_ms_p90"] = float(np.percentile(t, 90))
    cell.close()
    return res


def bench_episode(seed: int, n_objects: int) -> dict:
    """A headless oracle episode with a stream dense enough to keep the arm busy."""
    from cell.api import EpisodeConfig, run_episode
    from cell.waste import CATEGORIES

    cfg = CellConfig(seed=seed)
    cfg.conveyor.speed_mps = 0.1
    cfg.spawner.arrival_rate_per_s = 0.6
    s = run_episode(cfg, EpisodeConfig(planner="oracle", objects=n_objects, targets=CATEGORIES))
    return {"objects": n_objects, "arrival_rate_per_s": 0.6, "real_time_factor": s.real_time_factor,
            "picks_per_minute": s.picks_per_minute, "cycle_s_median": s.cycle_s_median,
            "grasp_success_rate": s.grasp_success_rate, "sim_seconds": s.sim_seconds, "wall_seconds": s.wall_seconds}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cell.benchmark", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--objects", type=int, default=10, help="objects on the belt (default %(default)s)")
    parser.add_argument("--steps", type=int, default=3000, help="physics steps to time (default %(default)s)")
    parser.add_argument("--repeats", type=int, default=30, help="renders per measurement (default %(default)s)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episode-objects", type=int, default=60, help="objects in the timed episode (default %(default)s)")
    parser.add_argument("--skip-motion", action="store_true", help="only physics and rendering")
    parser.add_argument("--objects-dir", default=None, metavar="DIR", help="spawn user meshes from DIR/catalog.json")
    parser.add_argument("--json", type=writable_file, default=None, metavar="PATH",
                        help="also write the figures as JSON")
    args = parser.parse_args(argv)
    if args.objects < 0 or args.steps < 100 or args.repeats < 1:
        parser.error("need --objects >= 0, --steps >= 100, --repeats >= 1")
    results = {"physics": [], "render": []}
    with user_errors():
        CellConfig(seed=args.seed).validate()
        if args.objects_dir:
            load_catalog(args.objects_dir)
    for speed in (0.0, 0.2):
        r = bench_physics(args.objects, args.steps, args.seed, speed, args.objects_dir)
        results["physics"].append(r)
        print(f"physics: {r['objects']} objects, belt {speed:.1f} m/s: mj_step median {r['step_us_median']:.1f} us "
              f"(p90 {r['step_us_p90']:.1f}), {r['contacts']} contacts, {r['awake_trees']}/{r['trees']} trees awake")
    for w, h in ((640, 480), (224, 224)):
        r = bench_render(w, h, args.repeats, args.seed, args.objects_dir)
        results["render"].append(r)
        print(f"render {r['size']}: rgb {r['rgb_ms_median']:.1f} ms, depth {r['depth_ms_median']:.1f} ms, "
              f"segmentation {r['segmentation_ms_median']:.1f} ms, all three {r['rgb+depth+segmentation_ms_median']:.1f} ms (medians)")
    if not args.skip_motion:
        from control.benchmark import run_benchmark

        r = run_benchmark(seed=args.seed, n_targets=1000, n_segments=5000)
        results["motion"] = dict(r.__dict__)
        print(f"IK: {100 * r.ik_success_rate:.1f} % of {r.ik_targets} top-down targets, median {r.ik_median_ms:.2f} ms; "
              f"ruckig: {r.ruckig_calculate_median_us:.1f} us per calculate, {r.plan_segment_median_us:.1f} us per "
              f"checked segment (medians)")
        e = bench_episode(args.seed, args.episode_objects)
        results["episode"] = e
        print(f"episode (oracle, all targets, {e['objects']} objects, 0.1 m/s, {e['arrival_rate_per_s']} objects/s): "
              f"{e['real_time_factor']:.1f}x real time, {e['picks_per_minute']:.1f} picks per simulated minute, "
              f"cycle {e['cycle_s_median']:.2f} s, grasp success {100 * e['grasp_success_rate']:.1f} %")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
