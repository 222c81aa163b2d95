"""Render one scene of the cell and write what the camera sees.

    python -m cell.inspect --seed 0 --out out/inspect

Writes rgb.png, depth.png (colour-mapped), depth.npy (metres), segmentation.png and scene.json
(objects with id, category, world pose and image bounding box; K; T_world_cam; belt speed).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
from PIL import Image

from cell.camera import Observation
from cell.cli import add_cell_arguments, config_from_args, user_errors
from cell.world import STREAM_APPEARANCE, Cell, build_cell, stream_rng
from perception.output_paths import writable_directory


def colorize_depth(depth_m: np.ndarray) -> np.ndarray:
    """Depth in metres to an RGB image (near bright, far dark; missing pixels black)."""
    from matplotlib import colormaps

    valid = depth_m > 0
    out = np.zeros(depth_m.shape + (3,), np.uint8)
    if valid.any():
        # The most common depth is the belt: show 0.3 m in front of it, where the objects are.
        hi = np.percentile(depth_m[valid], 60) + 0.005
        lo = hi - 0.3
        t = np.clip((hi - depth_m) / (hi - lo), 0, 1) ** 0.6
        out[valid] = (colormaps["turbo"](t[valid])[:, :3] * 255).astype(np.uint8)
    return out


def colorize_instances(instance_id: np.ndarray) -> np.ndarray:
    out = np.zeros(instance_id.shape + (3,), np.uint8)
    for i in np.unique(instance_id):
        if i < 0:
            continue
        rng = np.random.default_rng(int(i) + 12345)
        out[instance_id == i] = rng.integers(60, 256, size=3)
    return out


def scene_record(cell: Cell, obs: Observation) -> dict:
    objects = []
    for o in cell.objects():
        mask = obs.instance_id == o["id"]
        vs, us = np.nonzero(mask)
        bbox = [int(us.min()), int(vs.min()), int(us.max()), int(vs.max())] if len(us) else None
        objects.append({
            "id": int(o["id"]), "category": o["category"], "pos_m": np.round(o["pos_m"], 6).tolist(),
            "quat_wxyz": np.round(o["quat_wxyz"], 6).tolist(), "bbox_xyxy_px": bbox, "visible_px": int(mask.sum()),
            "source": o["source"],
        })
    return {
        "seed": cell.config.seed, "time_s": round(obs.time_s, 6), "belt_speed_mps": cell.config.conveyor.speed_mps,
        "belt_top_z_m": cell.layout.top_z_m, "clutter": cell.config.spawner.clutter,
        **obs.camera_record(),
        "depth": "z-depth in metres, float32, 0 = missing", "objects": objects,
    }


def render_scene(cell: Cell, *, n_objects: int, settle_s: float = 1.0) -> Observation:
    """Place objects in the view, let them come to rest, randomise the appearance and render."""
    cell.populate_view(n_objects)
    cell.settle(settle_s)
    cell.appearance.apply(stream_rng(cell.config.seed, STREAM_APPEARANCE))
    return cell.observe()


def write_scene(out_dir: Path, cell: Cell, obs: Observation) -> dict:
    out_dir.mkdir(parents=True, exist_ok=True)
    Image.fromarray(obs.rgb).save(out_dir / "rgb.png")
    Image.fromarray(colorize_depth(obs.depth_m)).save(out_dir / "depth.png")
    np.save(out_dir / "depth.npy", obs.depth_m)
    Image.fromarray(colorize_instances(obs.instance_id)).save(out_dir / "segmentation.png")
    record = scene_record(cell, obs)
    (out_dir / "scene.json").write_text(json.dumps(record, indent=2))
    return record


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cell.inspect", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_cell_arguments(parser)
    parser.add_argument("--out", type=writable_directory, default="out/inspect", metavar="DIR",
                        help="output directory (default %(default)s)")
    parser.add_argument("--objects", type=int, default=8, metavar="N", help="objects in the scene (default %(default)s)")
    args = parser.parse_args(argv)
    if args.objects < 0:
        parser.error("--objects must be >= 0")
    with user_errors():
        cfg = config_from_args(args)
        cell = build_cell(cfg)
        obs = render_scene(cell, n_objects=args.objects)
        record = write_scene(Path(args.out), cell, obs)
        cell.close()
    cats = ", ".join(o["category"] for o in record["objects"])
    print(f"wrote {args.out}/rgb.png, depth.png, depth.npy, segmentation.png, scene.json "
          f"({len(record['objects'])} objects: {cats})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
