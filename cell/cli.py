"""Shared pieces of the cell's command-line tools: common options and friendly errors."""

from __future__ import annotations

import argparse
import sys
from contextlib import contextmanager

from cell.config import CLUTTER_LEVELS, CellConfig, parse_category_mix
from cell.exceptions import CellError
from cell.waste import CatalogError


def add_cell_arguments(parser: argparse.ArgumentParser) -> None:
    d = CellConfig()
    parser.add_argument("--seed", type=int, default=d.seed, help="seed of everything random (default %(default)s)")
    parser.add_argument("--objects-dir", default=None, metavar="DIR",
                        help="directory with catalog.json of user meshes, spawned instead of procedural objects")
    parser.add_argument("--conveyor-speed", type=float, default=d.conveyor.speed_mps, metavar="M_PER_S",
                        help="belt speed in m/s, 0 to 0.5 (default %(default)s)")
    parser.add_argument("--clutter", choices=CLUTTER_LEVELS, default=d.spawner.clutter,
                        help="how objects are placed relative to each other (default %(default)s)")
    parser.add_argument("--category-mix", default=None, metavar="NAME=W,...",
                        help="relative weights of categories, e.g. metal_can=2,paper_box=1 (default: uniform)")
    parser.add_argument("--width", type=int, default=d.camera.width_px, help="camera width in px (default %(default)s)")
    parser.add_argument("--height", type=int, default=d.camera.height_px, help="camera height in px (default %(default)s)")
    parser.add_argument("--depth-noise", type=float, default=d.camera.depth_noise_std_m, metavar="M",
                        help="std of Gaussian depth noise in m (default %(default)s)")
    parser.add_argument("--missing-depth", type=float, default=d.camera.missing_depth_fraction, metavar="FRACTION",
                        help="fraction of depth pixels missing, 0 to 1 (default %(default)s)")
    parser.add_argument("--no-randomize", action="store_true", help="nominal lighting, colours and camera pose")


def config_from_args(args: argparse.Namespace) -> CellConfig:
    cfg = CellConfig(seed=args.seed)
    cfg.conveyor.speed_mps = args.conveyor_speed
    cfg.spawner.objects_dir = args.objects_dir
    cfg.spawner.clutter = args.clutter
    cfg.spawner.category_mix = parse_category_mix(args.category_mix)
    cfg.camera.width_px, cfg.camera.height_px = args.width, args.height
    cfg.camera.depth_noise_std_m = args.depth_noise
    cfg.camera.missing_depth_fraction = args.missing_depth
    if args.no_randomize:
        keep_nominal_appearance(cfg)
    return cfg.validate()


def keep_nominal_appearance(cfg: CellConfig) -> None:
    """Switch off every appearance randomisation: nominal lighting, colours and camera pose."""
    r = cfg.randomization
    r.lighting = r.belt_appearance = r.object_appearance = False
    r.camera_jitter_m = 0.0


@contextmanager
def user_errors():
    """Turn a user's mistake into one line on stderr and exit status 2, not a traceback."""
    try:
        yield
    except (CellError, CatalogError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
