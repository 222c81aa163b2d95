"""Render a grasp dataset from the cell: domain-randomised scenes, geometric labels, optional grasp trials.

    python -m perception.make_dataset --out data/sim --scenes 2000 --seed 0 --workers 2 --verify 50

Per scene `DIR/scene_XXXXX/`:
    rgb.png          uint8 RGB
    depth.tiff       float32 z-depth in metres (0 = missing)
    grasps.txt       one rectangle per line: ``u v theta_rad width_px jaw_px category`` (perception conventions:
                     theta is the opening axis from image +u, counter-clockwise on screen)
    boxes.json       objects: id (the value in instances.png), category, category_id, bbox_xyxy_px
    instances.png    uint16 instance ids, 0 background (cell instance id + 1)
    scene.json       K, T_world_cam, belt height, objects with world poses and label counts
and `DIR/dataset_card.json` + `DIR/README.md` (config, counts per category, label statistics, timing,
verification), and `DIR/dataset_settings.json` (the settings the scenes depend on, written first). Scene i
depends only on (seed, i): the object pool comes from (seed, i // scenes_per_pool) and everything else from
(seed, i). Scenes of one pool share object shapes, so scene.json carries
"object_key": "pool_XXXXX" for object-wise splits (`perception.formats.cell_format` reads it). A scene directory is written under a temporary name and renamed, so an
interrupted run resumes where it stopped (complete scenes are skipped); a run into a directory of scenes made with
other settings, or with more scenes than --scenes, is refused.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import shutil
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
from PIL import Image

from cell.config import CLUTTER_LEVELS, CellConfig
from cell.dataset.labels import ObjectLabels, scene_labels
from cell.exceptions import CellError
from cell.waste import CATEGORIES, CatalogError
from perception.output_paths import writable_directory

SCENE_FILES = ("rgb.png", "depth.tiff", "grasps.txt", "boxes.json", "instances.png", "scene.json")
MIXED_CLUTTER = "mixed"
STREAM_SCENE, STREAM_VERIFY = 101, 102
MIN_VERIFY_LIFT_M = 0.05
"""A held object must also have risen this much (m) with the 10 cm lift."""


@dataclass
class DatasetConfig:
    out: str
    scenes: int = 100
    seed: int = 0
    clutter: str = MIXED_CLUTTER
    """A clutter level for every scene, or "mixed": drawn per scene."""
    objects_dir: str | None = None
    workers: int = 1
    verify: int = 0
    width_px: int = 640
    height_px: int = 480
    min_objects: int = 3
    max_objects: int = 10
    scenes_per_pool: int = 50
    """Scenes that share one object pool (one cell build, about 1-2 s); pool i // scenes_per_pool."""
    settle_s: float = 1.0


def scene_name(index: int) -> str:
    return f"scene_{index:05d}"


def scene_complete(directory: Path) -> bool:
    return all((directory / f).is_file() for f in SCENE_FILES)


SCENE_SETTINGS = ("seed", "clutter", "objects_dir", "width_px", "height_px", "min_objects", "max_objects",
                  "scenes_per_pool", "settle_s")
"""The settings a scene's files depend on: a run into a directory that holds scenes must repeat them."""
SETTINGS_FILE = "dataset_settings.json"
"""Written before the first scene is rendered, so that an interrupted run can be checked when it resumes."""


def scene_settings(cfg: DatasetConfig) -> dict:
    return {name: getattr(cfg, name) for name in SCENE_SETTINGS}


def check_existing_scenes(root: Path, cfg: DatasetConfig) -> None:
    """Raise CellError unless the scenes already in `root` were made with `cfg`'s scene settings and all lie
    among its first `cfg.scenes`: resuming never mixes two datasets or leaves scenes out of the card."""
    indices = sorted(int(p.name[6:]) for p in root.glob("scene_*") if p.is_dir() and p.name[6:].isdigit())
    if not indices:
        return
    if (root / SETTINGS_FILE).is_file():
        recorded = json.loads((root / SETTINGS_FILE).read_text())
    elif (root / "dataset_card.json").is_file():
        recorded = json.loads((root / "dataset_card.json").read_text())["config"]
    else:
        raise CellError(f"{root} holds {len(indices)} scene directories but no record of the settings they were "
                        f"made with ({SETTINGS_FILE} or dataset_card.json); choose another --out")
    differ = [f"{name} {recorded.get(name)!r} there, {value!r} now" for name, value in scene_settings(cfg).items()
              if recorded.get(name) != value]
    if differ:
        raise CellError(f"{root} holds scenes made with other settings ({'; '.join(differ)}): repeat them to "
                        "resume that dataset, or choose another --out")
    if indices[-1] >= cfg.scenes:
        raise CellError(f"{root} holds scenes up to {scene_name(indices[-1])}; with --scenes {cfg.scenes} the card "
                        f"would leave them out: give --scenes {indices[-1] + 1} or more, or choose another --out")


def object_key(pool_index: int) -> str:
    """Object key of the scenes of one pool (they show the same object shapes): object-wise splits group by it."""
    return f"pool_{int(pool_index):05d}"


def pool_seed(seed: int, pool_index: int) -> int:
    return int(np.random.default_rng([int(seed), int(pool_index), 7]).integers(2**31 - 1))


def cell_config(cfg: DatasetConfig, pool_index: int) -> CellConfig:
    c = CellConfig(seed=pool_seed(cfg.seed, pool_index))
    c.camera.width_px, c.camera.height_px = cfg.width_px, cfg.height_px
    c.spawner.objects_dir = cfg.objects_dir
    if cfg.clutter != MIXED_CLUTTER:
        c.spawner.clutter = cfg.clutter
    return c.validate()


@dataclass
class Scene:
    index: int
    obs: object
    objects: list[dict]
    labels: list[ObjectLabels]
    clutter: str
    belt_top_z_m: float
    pool_index: int = 0


class SceneRenderer:
    """One cell (one object pool) that renders scenes from their index, each from the same start state."""

    def __init__(self, cfg: DatasetConfig, pool_index: int):
        from cell.world import build_cell

        self.cfg, self.pool_index = cfg, pool_index
        self.cell = build_cell(cell_config(cfg, pool_index))
        _ = self.cell.camera  # create the renderer before saving the start state
        # The whole start state: every MjData field (sleep state and warm starts included) and the sleep
        # policies that parking changes in the model, so that no scene depends on the one before it.
        self._start = mujoco.MjData(self.cell.model)
        mujoco.mj_copyData(self._start, self.cell.model, self.cell.data)
        self._sleep_policy = self.cell.model.tree_sleep_policy.copy()

    def reset(self, rng: np.random.Generator) -> None:
        cell = self.cell
        for slot in cell.pool.active_slots():
            cell.pool.park(cell.model, cell.data, slot)
        mujoco.mj_copyData(cell.data, cell.model, self._start)
        cell.model.tree_sleep_policy[:] = self._sleep_policy
        mujoco.mj_forward(cell.model, cell.data)
        cell.spawner.rng = np.random.default_rng(rng.integers(2**63))
        cell.spawner.next_instance_id = 0
        cell.camera.reseed_noise(np.random.default_rng(rng.integers(2**63)))
        cell.set_belt_speed(cell.config.conveyor.speed_mps)

    def render(self, index: int) -> Scene:
        cfg, cell = self.cfg, self.cell
        rng = np.random.default_rng([int(cfg.seed), int(index), STREAM_SCENE])
        self.reset(rng)
        clutter = cfg.clutter if cfg.clutter != MIXED_CLUTTER else str(rng.choice(CLUTTER_LEVELS))
        cell.spawner.config.clutter = clutter
        n = int(rng.integers(cfg.min_objects, cfg.max_objects + 1))
        cell.populate_view(n)
        cell.settle(cfg.settle_s)
        cell.appearance.apply(np.random.default_rng(rng.integers(2**63)))
        obs = cell.observe()
        objects = []
        for s in cell.pool.active_slots():
            pos, quat = cell.pool.pose(cell.data, s)
            objects.append({"id": s.instance_id, "category": s.category, "obj": s.obj, "pos_m": pos,
                            "quat_wxyz": quat, "body_id": s.body_id, "source": s.obj.source})
        labels = scene_labels(objects, obs.instance_id, obs.intrinsics, obs.extrinsics,
                              belt_top_z_m=cell.layout.top_z_m)
        return Scene(index, obs, objects, labels, clutter, cell.layout.top_z_m, self.pool_index)

    def close(self) -> None:
        self.cell.close()


# --- writing -------------------------------------------------------------------------------------------------
def write_scene(root: Path, scene: Scene) -> None:
    from perception.formats.image_files import write_depth_tiff, write_rgb_png

    final = root / scene_name(scene.index)
    tmp = root / f".tmp_{scene_name(scene.index)}_{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    obs = scene.obs
    write_rgb_png(tmp / "rgb.png", obs.rgb)
    write_depth_tiff(tmp / "depth.tiff", obs.depth_m)
    Image.fromarray((np.maximum(obs.instance_id, -1) + 1).astype(np.uint16)).save(tmp / "instances.png")
    lines = []
    for lab in scene.labels:
        for r in lab.rectangles:
            lines.append(f"{r.u_px:.3f} {r.v_px:.3f} {r.theta_rad:.6f} {r.width_px:.3f} {r.jaw_px:.3f} {r.category}")
    (tmp / "grasps.txt").write_text("".join(line + "\n" for line in lines))
    boxes = [{"id": lab.instance_id + 1, "category": lab.category, "category_id": lab.category_id,
              "bbox_xyxy_px": list(lab.bbox_xyxy_px), "visible_px": lab.visible_px}
             for lab in scene.labels if lab.bbox_xyxy_px is not None]
    (tmp / "boxes.json").write_text(json.dumps({"objects": boxes}, indent=1))
    by_id = {lab.instance_id: lab for lab in scene.labels}
    record = {
        "index": scene.index, "object_key": object_key(scene.pool_index), "pool_index": scene.pool_index,
        "clutter": scene.clutter, "belt_top_z_m": scene.belt_top_z_m,
        **obs.camera_record(),
        "depth": "depth.tiff: z-depth in metres, float32, 0 = missing",
        "instances": "instances.png: uint16, 0 background, else the object's id (cell instance id + 1)",
        "objects": [{
            "id": o["id"] + 1, "category": o["category"], "category_id": by_id[o["id"]].category_id,
            "pos_m": np.round(o["pos_m"], 6).tolist(), "quat_wxyz": np.round(o["quat_wxyz"], 6).tolist(),
            "bbox_xyxy_px": list(by_id[o["id"]].bbox_xyxy_px) if by_id[o["id"]].bbox_xyxy_px else None,
            "visible_px": by_id[o["id"]].visible_px, "rectangles": len(by_id[o["id"]].rectangles),
            "rejected": dict(by_id[o["id"]].rejected), "unlabelled_by": by_id[o["id"]].main_rejection(),
            "source": o["source"]} for o in scene.objects],
    }
    (tmp / "scene.json").write_text(json.dumps(record, indent=1))
    if final.exists():
        shutil.rmtree(final)  # an incomplete scene from an interrupted run
    tmp.rename(final)


_WORKER: dict = {}


def _render_block(args: tuple[DatasetConfig, int, list[int]]) -> list[tuple[int, float]]:
    """Worker: render and write the scenes of one block (all from one pool); returns (index, seconds)."""
    cfg, pool_index, indices = args
    renderer = _WORKER.get("renderer")
    if renderer is None or renderer.pool_index != pool_index:
        if renderer is not None:
            renderer.close()
        renderer = _WORKER["renderer"] = SceneRenderer(cfg, pool_index)
    out = []
    for i in indices:
        t0 = time.perf_counter()
        write_scene(Path(cfg.out), renderer.render(i))
        out.append((i, time.perf_counter() - t0))
    return out


def plan_blocks(cfg: DatasetConfig, todo: list[int]) -> list[tuple[DatasetConfig, int, list[int]]]:
    """Blocks of scenes to render: each within one pool, small enough to spread over the workers."""
    per = max(1, min(25, math.ceil(len(todo) / max(1, 4 * cfg.workers))))
    blocks, by_pool = [], {}
    for i in todo:
        by_pool.setdefault(i // cfg.scenes_per_pool, []).append(i)
    for pool_index, idx in sorted(by_pool.items()):
        for k in range(0, len(idx), per):
            blocks.append((cfg, pool_index, idx[k:k + per]))
    return blocks


def generate(cfg: DatasetConfig, *, progress: bool = True) -> dict:
    """Render every missing scene of `cfg`; returns {"generated", "skipped", "seconds", "scene_seconds"}."""
    from tqdm import tqdm

    root = Path(cfg.out)
    root.mkdir(parents=True, exist_ok=True)
    todo = [i for i in range(cfg.scenes) if not scene_complete(root / scene_name(i))]
    t0 = time.perf_counter()
    times = []
    blocks = plan_blocks(cfg, todo)
    bar = tqdm(total=len(todo), desc="scenes", unit="scene", disable=not progress or not todo)
    if cfg.workers <= 1 or len(blocks) <= 1:
        for block in blocks:
            res = _render_block(block)
            times += [t for _, t in res]
            bar.update(len(res))
        if "renderer" in _WORKER:
            _WORKER.pop("renderer").close()
    else:
        ctx = mp.get_context("spawn")
        with ctx.Pool(min(cfg.workers, len(blocks))) as pool:
            for res in pool.imap_unordered(_render_block, blocks):
                times += [t for _, t in res]
                bar.update(len(res))
    bar.close()
    for stale in root.glob(".tmp_scene_*"):
        shutil.rmtree(stale, ignore_errors=True)
    return {"generated": len(todo), "skipped": cfg.scenes - len(todo), "seconds": time.perf_counter() - t0,
            "scene_seconds": times}


# --- statistics and the card ----------------------------------------------------------------------------------
def dataset_statistics(root: Path, scenes: int) -> dict:
    per_cat_objects = {c: 0 for c in [*CATEGORIES, "other"]}
    per_cat_rects = {c: 0 for c in per_cat_objects}
    rects_per_object, widths, n_rects, labelled = [], [], 0, 0
    unlabelled_by: dict[str, int] = {}
    per_cat_unlabelled = {c: 0 for c in per_cat_objects}
    for i in range(scenes):
        d = root / scene_name(i)
        rec = json.loads((d / "scene.json").read_text())
        for o in rec["objects"]:
            if o["visible_px"] <= 0:
                continue
            per_cat_objects[o["category"]] = per_cat_objects.get(o["category"], 0) + 1
            per_cat_rects[o["category"]] = per_cat_rects.get(o["category"], 0) + o["rectangles"]
            rects_per_object.append(o["rectangles"])
            labelled += o["rectangles"] > 0
            if o["rectangles"] == 0:  # datasets made before the labeller told why have no "unlabelled_by"
                per_cat_unlabelled[o["category"]] = per_cat_unlabelled.get(o["category"], 0) + 1
                check = o.get("unlabelled_by") or "not recorded"
                unlabelled_by[check] = unlabelled_by.get(check, 0) + 1
        for line in (d / "grasps.txt").read_text().splitlines():
            widths.append(float(line.split()[3]))
            n_rects += 1
    rpo = np.array(rects_per_object or [0])
    w = np.array(widths or [0.0])
    hist, edges = np.histogram(w, bins=[0, 20, 30, 40, 50, 60, 70, 80, 100, 1000])
    return {
        "scenes": scenes, "objects": int(len(rects_per_object)), "objects_with_labels": int(labelled),
        "rectangles": n_rects,
        "unlabelled_objects_by_check": dict(sorted(unlabelled_by.items(), key=lambda kv: -kv[1])),
        "objects_per_category": {k: v for k, v in per_cat_objects.items() if v},
        "rectangles_per_category": {k: v for k, v in per_cat_rects.items() if per_cat_objects.get(k)},
        "objects_without_labels_per_category": {k: v for k, v in per_cat_unlabelled.items() if per_cat_objects.get(k)},
        "rectangles_per_object": {"mean": round(float(rpo.mean()), 2), "median": float(np.median(rpo)),
                                  "min": int(rpo.min()), "max": int(rpo.max())},
        "width_px": {"mean": round(float(w.mean()), 2), "p5": round(float(np.percentile(w, 5)), 2),
                     "p50": round(float(np.percentile(w, 50)), 2), "p95": round(float(np.percentile(w, 95)), 2),
                     "histogram": {f"{int(a)}-{int(b)}": int(h) for a, b, h in zip(edges[:-1], edges[1:], hist)}},
    }


def write_card(root: Path, cfg: DatasetConfig, stats: dict, run: dict, verification: dict | None) -> dict:
    t = run["scene_seconds"]
    card = {
        "name": root.name, "generator": "cell.dataset.generate (python -m perception.make_dataset)",
        "config": asdict(cfg),
        "layout": {"files": list(SCENE_FILES), "grasps.txt": "u v theta_rad width_px jaw_px category",
                   "theta": "opening axis from image +u, counter-clockwise on screen: (cos t, -sin t) in (u, v)",
                   "category": "1..13 in cell.waste.CATEGORIES order, -1 unknown (user objects)",
                   "categories": list(CATEGORIES)},
        "statistics": stats,
        "generation": {"generated_this_run": run["generated"], "skipped_existing": run["skipped"],
                       "wall_s": round(run["seconds"], 2),
                       "mean_scene_s_per_worker": round(float(np.mean(t)), 4) if t else None,
                       "scenes_per_s": round(run["generated"] / run["seconds"], 3) if run["generated"] else None},
        "verification": verification,
    }
    (root / "dataset_card.json").write_text(json.dumps(card, indent=2))
    lines = [f"# {root.name}: simulated waste grasp dataset", "",
             "Rendered by `python -m perception.make_dataset` (generator in `cell.dataset`).", "",
             f"- scenes: {stats['scenes']}, objects: {stats['objects']}, rectangles: {stats['rectangles']}",
             f"- rectangles per object: {stats['rectangles_per_object']}",
             f"- width_px: {stats['width_px']}",
             f"- objects without labels: {stats['objects'] - stats['objects_with_labels']}, by the check that "
             f"turned down most of their candidates (`cell.dataset.labels`): {stats['unlabelled_objects_by_check']}",
             f"- config: `{json.dumps(asdict(cfg))}`", "", "| category | objects | without labels | rectangles |",
             "|---|---|---|---|"]
    for c, n in stats["objects_per_category"].items():
        lines.append(f"| {c} | {n} | {stats['objects_without_labels_per_category'].get(c, 0)} | "
                     f"{stats['rectangles_per_category'].get(c, 0)} |")
    lines += ["", f"Generation: {card['generation']}", ""]
    if verification:
        lines.append(f"Verification (grasp trials in the cell, belt stopped): hold fraction "
                     f"{verification['hold_fraction']} of {verification['trials']} trials.")
    lines += ["", "Files per scene: " + ", ".join(SCENE_FILES) + ". See dataset_card.json for the conventions.", ""]
    (root / "README.md").write_text("\n".join(lines))
    return card


# --- verification by grasp trials --------------------------------------------------------------------------------
def _rectangle_count(directory: Path) -> int | None:
    f = directory / "grasps.txt"
    return len(f.read_text().splitlines()) if f.is_file() else None


def verify_labels(cfg: DatasetConfig, m: int, *, progress: bool = True) -> dict:
    """Try `m` labels (a seeded sample across the scenes) with the arm in the cell; fraction that holds.

    Each trial starts from the scene's settled state (a full MjData copy, mj_copyData), belt stopped, runs
    `control.PickExecutor` to a drop point above the category's bin, and checks that the object touches
    both pads 0.5 s after the 10 cm lift and has risen at least 5 cm (friction only). The state is restored after each trial.
    """
    from tqdm import tqdm

    from cell.episode import HOLD_CHECK_AFTER_LIFT_S, pick_request
    from control import PickExecutor, PickPlanningError, TopDownIK, pad_contacts

    rng = np.random.default_rng([int(cfg.seed), STREAM_VERIFY])
    root = Path(cfg.out)
    on_disk = {i: _rectangle_count(root / scene_name(i)) for i in range(cfg.scenes)}
    pool_of = [i for i, n in on_disk.items() if n != 0] or list(range(cfg.scenes))  # scenes with labels
    picks = rng.choice(pool_of, size=m)
    mismatched = 0
    by_scene: dict[int, int] = {}
    for i in picks:
        by_scene[int(i)] = by_scene.get(int(i), 0) + 1
    ik = TopDownIK()
    renderer, trials = None, []
    bar = tqdm(total=m, desc="verify", unit="trial", disable=not progress)
    for index in sorted(by_scene):
        pool_index = index // cfg.scenes_per_pool
        if renderer is None or renderer.pool_index != pool_index:
            if renderer is not None:
                renderer.close()
            renderer = SceneRenderer(cfg, pool_index)
        scene = renderer.render(index)
        if on_disk[index] is not None and on_disk[index] != sum(len(lab.rectangles) for lab in scene.labels):
            mismatched += 1  # the scene on disk was made with other settings or code
        cell = renderer.cell
        model, data = cell.model, cell.data
        # A label per draw: an object uniformly among the labelled ones, then one of its labels (so that
        # round objects with many labels do not crowd out the rest).
        labelled = [lab for lab in scene.labels if lab.world_grasps]
        if not labelled:
            bar.update(by_scene[index])
            continue
        candidates, seen = [], set()
        for _ in range(4 * by_scene[index]):
            lab = labelled[int(rng.integers(len(labelled)))]
            k = int(rng.integers(len(lab.world_grasps)))
            if (lab.instance_id, k) not in seen:
                seen.add((lab.instance_id, k))
                candidates.append((lab, lab.world_grasps[k]))
            if len(candidates) == by_scene[index]:
                break
        chosen = range(len(candidates))
        saved = mujoco.MjData(model)  # the settled scene: every field, restored before and after each trial
        mujoco.mj_copyData(saved, model, data)
        saved_policy = model.tree_sleep_policy.copy()
        speed = cell.belt_speed_mps
        body_of = {o["id"]: o["body_id"] for o in scene.objects}
        for k in chosen:
            lab, g = candidates[int(k)]
            mujoco.mj_copyData(data, model, saved)
            model.tree_sleep_policy[:] = saved_policy
            mujoco.mj_forward(model, data)
            cell.set_belt_speed(0.0)
            executor = PickExecutor(model, data, cell.robot, T_world_base=cell.T_world_base, ik=ik)
            request, _ = pick_request(cell, replace(g, time_s=float(data.time)))
            trial = {"scene": index, "object_id": lab.instance_id + 1, "category": g.category,
                     "width_m": round(float(g.width_m), 4), "yaw_rad": round(float(g.yaw_rad), 4)}
            try:
                plan = executor.plan(request, now_s=float(data.time))
            except PickPlanningError as exc:
                trial.update(outcome="unreachable", reason=str(getattr(exc, "reason", "")))
                trials.append(trial)
                bar.update(1)
                continue
            body = body_of[lab.instance_id]
            z0 = float(data.xpos[body][2])
            executor.start(plan)
            while data.time < plan.t_lifted + HOLD_CHECK_AFTER_LIFT_S:
                executor.update()
                mujoco.mj_step(model, data)
            left, right = pad_contacts(model, data, cell.robot, body)
            lift = float(data.xpos[body][2]) - z0
            trial["lift_m"] = round(lift, 4)
            trial["outcome"] = "held" if (left and right and lift > MIN_VERIFY_LIFT_M) else "dropped"
            trials.append(trial)
            bar.update(1)
        mujoco.mj_copyData(data, model, saved)
        model.tree_sleep_policy[:] = saved_policy
        mujoco.mj_forward(model, data)
        cell.set_belt_speed(speed)
        bar.update(by_scene[index] - len(chosen))
    bar.close()
    if renderer is not None:
        renderer.close()
    tried = [t for t in trials if t["outcome"] != "unreachable"]
    held = sum(t["outcome"] == "held" for t in tried)
    per_cat: dict[str, list[int]] = {}
    for t in tried:
        per_cat.setdefault(t["category"], [0, 0])
        per_cat[t["category"]][0] += t["outcome"] == "held"
        per_cat[t["category"]][1] += 1
    return {"requested": m, "trials": len(tried), "held": held,
            "hold_fraction": round(held / len(tried), 4) if tried else None,
            "unreachable": len(trials) - len(tried), "scenes_differing_from_disk": mismatched,
            "per_category": {c: f"{h}/{n}" for c, (h, n) in sorted(per_cat.items())},
            "method": "PickExecutor from the scene's settled state, belt stopped, both pads touch the object "
                      "0.5 s after a 10 cm lift (friction only)", "trials_detail": trials}


# --- CLI ------------------------------------------------------------------------------------------------------
def build_parser(prog: str = "python -m perception.make_dataset") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=writable_directory, required=True, metavar="DIR",
                   help="dataset directory (created; existing scenes kept)")
    p.add_argument("--scenes", type=int, default=100, metavar="N", help="number of scenes (default %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="dataset seed (default %(default)s)")
    p.add_argument("--clutter", choices=(MIXED_CLUTTER, *CLUTTER_LEVELS), default=MIXED_CLUTTER,
                   help="object placement; 'mixed' draws one level per scene (default %(default)s)")
    p.add_argument("--objects-dir", default=None, metavar="DIR", help="catalog.json of user meshes instead of procedural objects")
    p.add_argument("--workers", type=int, default=1, metavar="K", help="processes rendering scenes (default %(default)s)")
    p.add_argument("--verify", type=int, default=0, metavar="M",
                   help="test M labels with grasp trials in the cell and report the hold fraction (default 0)")
    p.add_argument("--size", default="640x480", metavar="WxH", help="image size in pixels (default %(default)s)")
    p.add_argument("--objects", default="3-10", metavar="MIN-MAX", help="objects per scene (default %(default)s)")
    p.add_argument("--scenes-per-pool", type=int, default=50, metavar="P",
                   help="scenes sharing one pool of object shapes (default %(default)s)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def config_from_args(parser: argparse.ArgumentParser, args: argparse.Namespace) -> DatasetConfig:
    if args.scenes < 1:
        parser.error(f"--scenes must be >= 1, got {args.scenes}")
    if args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    if args.seed < 0:
        parser.error(f"--seed must be >= 0, got {args.seed}")
    if args.verify < 0:
        parser.error(f"--verify must be >= 0, got {args.verify}")
    if args.scenes_per_pool < 1:
        parser.error(f"--scenes-per-pool must be >= 1, got {args.scenes_per_pool}")
    try:
        w, h = (int(x) for x in args.size.lower().split("x"))
    except ValueError:
        parser.error(f"--size must look like 640x480, got {args.size!r}")
    try:
        lo, hi = (int(x) for x in args.objects.split("-"))
    except ValueError:
        parser.error(f"--objects must look like 3-10, got {args.objects!r}")
    if not 1 <= lo <= hi <= 30:
        parser.error(f"--objects needs 1 <= MIN <= MAX <= 30, got {args.objects!r}")
    return DatasetConfig(out=str(args.out), scenes=args.scenes, seed=args.seed, clutter=args.clutter,
                         objects_dir=args.objects_dir, workers=args.workers, verify=args.verify, width_px=w,
                         height_px=h, min_objects=lo, max_objects=hi, scenes_per_pool=args.scenes_per_pool)


def run(cfg: DatasetConfig, *, progress: bool = True) -> dict:
    """Generate, (optionally) verify, write the card; returns the card."""
    cell_config(cfg, 0)  # validate the cell settings before any work
    root = Path(cfg.out)
    check_existing_scenes(root, cfg)
    root.mkdir(parents=True, exist_ok=True)
    (root / SETTINGS_FILE).write_text(json.dumps(scene_settings(cfg), indent=2))
    result = generate(cfg, progress=progress)
    stats = dataset_statistics(root, cfg.scenes)
    verification = verify_labels(cfg, cfg.verify, progress=progress) if cfg.verify else None
    return write_card(root, cfg, stats, result, verification)


def main(argv: list[str] | None = None, *, prog: str = "python -m perception.make_dataset") -> int:
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    cfg = config_from_args(parser, args)
    try:
        card = run(cfg, progress=not args.no_progress)
    except (CellError, CatalogError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    g, s = card["generation"], card["statistics"]
    print(f"{cfg.out}: {cfg.scenes} scenes ({g['generated_this_run']} rendered, {g['skipped_existing']} already there) "
          f"in {g['wall_s']} s; {s['objects']} objects, {s['rectangles']} rectangles "
          f"({s['rectangles_per_object']['mean']} per object)")
    if card["verification"]:
        v = card["verification"]
        print(f"verify: {v['held']}/{v['trials']} held (hold fraction {v['hold_fraction']}), "
              f"{v['unreachable']} unreachable")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(prog="python -m cell.dataset.generate"))
