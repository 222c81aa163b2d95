"""Recording an episode for `python -m cell.replay DIR`, and reading it back.

A recording directory holds:

    meta.json        format, seed, planner, rate, frames, duration, whether the files are complete and how
                     the episode ended ("finished", "stopped (reset)", "stopped (quit)")
    geometry.*, objects/NNN.glb   what the view draws (`SceneGeometry.save`)
    poses.npz        per frame, every `1 / rate_hz` simulated seconds: time_s (N,), prim_position_m
                     (N, P, 3), prim_wxyz (N, P, 4), slot_position_m (N, S, 3), slot_wxyz (N, S, 4),
                     slot_active (N, S); float32 world poses (m, wxyz)
    stats.jsonl      a `RunStats` whenever the counts or the status change
    picks.jsonl      {"time_s", "pick": PickView or null} whenever the pick under way changes
    images.jsonl     {"time_s", "rgb", "depth", "quality"}: JPEG files under images/, as the view showed them

No viser here: a headless run records with `--save-states DIR` as well.
"""

from __future__ import annotations

import bisect
import json
import zipfile
from pathlib import Path

import numpy as np
from PIL import Image

from cell.exceptions import CellError
from cell.viewer.episode_view import EpisodeView
from cell.viewer.overlays import CameraImages
from cell.viewer.pick_view import PickView
from cell.viewer.scene_geometry import InstancePoses, SceneGeometry
from cell.viewer.stats import RunStats

FORMAT = "waste-cell-states/1"
DEFAULT_RATE_HZ = 20.0
_POSE_FIELDS = ("prim_position_m", "prim_wxyz", "slot_position_m", "slot_wxyz", "slot_active")


def prepare_directory(directory: Path) -> Path:
    """Check that `directory` can take a recording (new, empty or an older recording) and create it."""
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise CellError(f"--save-states {directory}: is a file, not a directory")
    if directory.is_dir() and any(directory.iterdir()) and not (directory / "meta.json").exists():
        raise CellError(f"--save-states {directory}: the directory is not empty and holds no recording; "
                        f"choose a new or empty directory")
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CellError(f"--save-states {directory}: cannot create it ({exc.strerror})") from None
    return directory


class StateRecorder:
    """Records an episode through its `EpisodeView`; call `record()` after every physics step."""

    def __init__(self, directory: Path, view: EpisodeView, *, rate_hz: float = DEFAULT_RATE_HZ):
        self.directory = prepare_directory(directory)
        self.view = view
        self.rate_hz = rate_hz
        for old in ("poses.npz", "stats.jsonl", "picks.jsonl", "images.jsonl"):
            (self.directory / old).unlink(missing_ok=True)
        view.geometry.save(self.directory)
        (self.directory / "images").mkdir(exist_ok=True)
        self._frames: dict[str, list] = {k: [] for k in ("time_s", *_POSE_FIELDS)}
        self._stats = open(self.directory / "stats.jsonl", "w")
        self._picks = open(self.directory / "picks.jsonl", "w")
        self._images = open(self.directory / "images.jsonl", "w")
        self._next_s = 0.0
        self._last_counts = None
        self._pick_serial = -1
        self._image_serial = -1
        self._write_meta(complete=False)
        self.closed = False

    def record(self, *, status: str = "running") -> None:
        """Take a frame if one is due at the cell's time (cheap otherwise)."""
        t = self.view.cell.time_s
        if t + 1e-9 < self._next_s:
            return
        self._next_s = t + 1.0 / self.rate_hz
        self._take(status)

    def _take(self, status: str) -> None:
        view = self.view
        poses = view.poses()
        self._frames["time_s"].append(poses.time_s)
        for k in _POSE_FIELDS:
            self._frames[k].append(getattr(poses, k))
        stats = view.stats(status=status)
        if (stats.counts(), stats.status) != self._last_counts:
            self._last_counts = (stats.counts(), stats.status)
            self._stats.write(json.dumps(stats.to_dict()) + "\n")
        view.update_pick()
        if view.pick_serial != self._pick_serial:
            self._pick_serial = view.pick_serial
            self._picks.write(json.dumps({"time_s": round(poses.time_s, 4),
                                          "pick": None if view.pick is None else view.pick.to_dict()}) + "\n")
        view.update_images()
        if view.images is not None and view.images_serial != self._image_serial:
            self._image_serial = view.images_serial
            self._write_images(view.images)

    def _write_images(self, images: CameraImages) -> None:
        entry = {"time_s": round(images.time_s, 4)}
        for name in ("rgb", "depth", "quality"):
            arr = getattr(images, name)
            if arr is None:
                entry[name] = None
                continue
            rel = f"images/{self.view.images_serial:06d}_{name}.jpg"
            Image.fromarray(arr).save(self.directory / rel, quality=85)
            entry[name] = rel
        self._images.write(json.dumps(entry) + "\n")

    def _write_meta(self, *, complete: bool, status: str = "running") -> None:
        ep = self.view.episode
        times = self._frames["time_s"]
        meta = {"format": FORMAT, "seed": int(ep.cell.config.seed), "planner": ep.planner.name, "rate_hz": self.rate_hz,
                "frames": len(times), "duration_s": round(times[-1], 4) if times else 0.0, "complete": complete,
                "status": status}
        (self.directory / "meta.json").write_text(json.dumps(meta, indent=2))

    def close(self, *, status: str = "finished") -> None:
        """Take a last frame, then write the poses and the metadata."""
        if self.closed:
            return
        self._take(status)
        for f in (self._stats, self._picks, self._images):
            f.close()
        arrays = {k: np.asarray(v) for k, v in self._frames.items()}
        np.savez_compressed(self.directory / "poses.npz", **arrays)
        self._write_meta(complete=True, status=status)
        self.closed = True


def _read_jsonl(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


class Recording:
    """A recording opened for replay; `Recording.open(DIR)` explains what is wrong with a bad DIR."""

    def __init__(self, directory: Path, meta: dict, geometry: SceneGeometry, frames: dict[str, np.ndarray],
                 stats: list[RunStats], picks: list[dict], images: list[dict]):
        self.directory = directory
        self.meta = meta
        self.geometry = geometry
        self._frames = frames
        self.times_s: np.ndarray = frames["time_s"]
        self.stats = stats
        self._stats_t = [s.time_s for s in stats]
        self._picks = picks
        self._picks_t = [p["time_s"] for p in picks]
        self._images = images
        self._images_t = [e["time_s"] for e in images]
        self._image_cache: dict[int, CameraImages] = {}

    @classmethod
    def open(cls, directory: str | Path) -> "Recording":
        d = Path(directory)
        if not d.exists():
            raise CellError(f"no recording at {d}: the directory does not exist "
                            f"(record one with: python -m cell.run_episode --save-states {d})")
        if not d.is_dir():
            raise CellError(f"{d} is a file; a recording is a directory written by --save-states")
        if not (d / "meta.json").exists():
            raise CellError(f"{d} holds no recording (no meta.json); record one with "
                            f"python -m cell.run_episode --save-states {d}")
        try:
            meta = json.loads((d / "meta.json").read_text())
            if meta.get("format") != FORMAT:
                raise CellError(f"{d}/meta.json is of format {meta.get('format')!r}, not {FORMAT!r}")
            if not (d / "poses.npz").exists():
                raise CellError(f"{d} is an unfinished recording (no poses.npz): the recording process "
                                f"stopped before it could write it")
            with np.load(d / "poses.npz") as z:
                frames = {k: z[k] for k in ("time_s", *_POSE_FIELDS)}
            if len(frames["time_s"]) == 0:
                raise CellError(f"{d} holds a recording without frames")
            geometry = SceneGeometry.load(d)
            stats = [RunStats.from_dict(x) for x in _read_jsonl(d / "stats.jsonl")]
            picks = _read_jsonl(d / "picks.jsonl")
            images = _read_jsonl(d / "images.jsonl")
        except CellError:
            raise
        except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
            raise CellError(f"{d} is not a readable recording: {type(exc).__name__}: {exc}") from None
        if frames["slot_active"].shape[1] != geometry.n_slots:
            raise CellError(f"{d}: poses.npz and geometry.npz disagree on the number of objects")
        return cls(d, meta, geometry, frames, stats, picks, images)

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1])

    def __len__(self) -> int:
        return len(self.times_s)

    def frame_index(self, time_s: float) -> int:
        """The last frame at or before `time_s` (the first frame before the recording starts)."""
        return max(int(np.searchsorted(self.times_s, time_s + 1e-9, side="right")) - 1, 0)

    def poses(self, index: int) -> InstancePoses:
        f = self._frames
        return InstancePoses(float(f["time_s"][index]), *(f[k][index] for k in _POSE_FIELDS))

    def stats_at(self, time_s: float) -> RunStats | None:
        """The counts as they were at `time_s`, with the clock at `time_s`."""
        i = bisect.bisect_right(self._stats_t, time_s + 1e-9) - 1
        if i < 0:
            return None
        s = RunStats.from_dict(self.stats[i].to_dict())
        s.time_s = float(time_s)
        return s

    def history_until(self, time_s: float) -> list[RunStats]:
        return self.stats[:bisect.bisect_right(self._stats_t, time_s + 1e-9)]

    def pick_at(self, time_s: float) -> tuple[int, PickView | None]:
        """(index of the entry, the pick under way) at `time_s`; index -1 before the first entry."""
        i = bisect.bisect_right(self._picks_t, time_s + 1e-9) - 1
        if i < 0 or self._picks[i]["pick"] is None:
            return i, None
        return i, PickView.from_dict(self._picks[i]["pick"])

    def images_at(self, time_s: float) -> tuple[int, CameraImages | None]:
        """(index of the entry, the camera images last shown) at `time_s`; index -1 before the first."""
        i = bisect.bisect_right(self._images_t, time_s + 1e-9) - 1
        if i < 0:
            return i, None
        if i not in self._image_cache:
            e = self._images[i]

            def load(rel):
                return None if rel is None else np.asarray(Image.open(self.directory / rel).convert("RGB"))

            try:
                self._image_cache[i] = CameraImages(float(e["time_s"]), load(e["rgb"]), load(e["depth"]),
                                                    load(e["quality"]))
            except OSError:  # a lost or damaged image file: show none rather than stop the replay
                self._image_cache[i] = None
        return i, self._image_cache[i]
