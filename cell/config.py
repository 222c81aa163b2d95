"""Typed configuration of the cell: one source of defaults, overridable from the CLI.

World frame: +x downstream along the belt, +z up, origin on the belt centre line under the camera,
z = 0 on the floor. Units: metres, seconds, kilograms, degrees where the name says so.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from cell.exceptions import ConfigError
from cell.waste.categories import CATEGORIES

MAX_BELT_SPEED_MPS = 0.5

Clutter = Literal["isolated", "touching", "overlapping"]
CLUTTER_LEVELS: tuple[str, ...] = ("isolated", "touching", "overlapping")


@dataclass
class ConveyorConfig:
    speed_mps: float = 0.1
    """Belt surface speed along +x, 0 to 0.5 m/s; settable at run time."""
    start_x_m: float = -0.9
    """Upstream end of the belt (objects enter here)."""
    end_x_m: float = 0.6
    """Downstream end of the belt (objects fall off into the residue bin)."""
    width_m: float = 0.40
    top_z_m: float = 0.75
    """Height of the belt surface above the floor."""
    rail_height_m: float = 0.04
    friction: float = 0.8


@dataclass
class CameraConfig:
    width_px: int = 640
    height_px: int = 480
    fovy_deg: float = 45.0
    height_above_belt_m: float = 0.80
    center_x_m: float = 0.0
    """The camera looks straight down at (center_x_m, 0) on the belt: the pick zone."""
    depth_noise_std_m: float = 0.0
    """Gaussian z-depth noise, 0 for perfect depth."""
    missing_depth_fraction: float = 0.0
    """Fraction of depth pixels dropped to 0 (missing), in small blobs like a real sensor."""


@dataclass
class RandomizationConfig:
    lighting: bool = True
    belt_appearance: bool = True
    object_appearance: bool = True
    camera_jitter_m: float = 0.002
    """Standard deviation of the camera position jitter (and 0.3 deg of tilt per 2 mm)."""


def default_bins() -> dict[str, list[str]]:
    return {
        "plastics": ["plastic_bottle", "plastic_container"],
        "metal": ["metal_can"],
        "paper": ["paper_box", "paper_cup"],
        "glass": ["glass_bottle", "glass_cup"],
    }


@dataclass
class BinsConfig:
    groups: dict[str, list[str]] = field(default_factory=default_bins)
    """Bin name -> categories sorted into it (one sorting bin per group, at most 4)."""
    positions_xy_m: list[tuple[float, float]] | None = None
    """Bin centres (x, y) in world metres, in the order of `groups`; None: the default layout beside the arm."""
    targets: tuple[str, ...] | None = None
    """Categories the arm will pick (set by the episode): the busiest bins get the places nearest the belt."""

    def bin_for_category(self, category: str) -> str:
        """The bin a picked object of `category` belongs in: its sorting bin, else the reject bin."""
        for name, cats in self.groups.items():
            if category in cats:
                return name
        return "reject"

    def bin_names(self) -> tuple[str, ...]:
        return (*self.groups, "reject")

    @property
    def target_categories(self) -> tuple[str, ...]:
        return tuple(c for cats in self.groups.values() for c in cats)


@dataclass
class SpawnerConfig:
    arrival_rate_per_s: float = 0.25
    """Mean number of objects entering the belt per second (Poisson stream with a minimum gap of 0.5 s);
    the default is about what one arm can clear when it picks everything (15 a minute)."""
    category_mix: dict[str, float] | None = None
    """Relative weight per category; None: every category equally likely."""
    clutter: Clutter = "isolated"
    pool_per_category: int = 3
    """Pre-built bodies per category that the stream recycles (bodies are never compiled mid-run)."""
    objects_dir: str | None = None
    """Directory with catalog.json of user meshes, spawned instead of the procedural objects."""


@dataclass
class CellConfig:
    seed: int = 0
    conveyor: ConveyorConfig = field(default_factory=ConveyorConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    bins: BinsConfig = field(default_factory=BinsConfig)
    spawner: SpawnerConfig = field(default_factory=SpawnerConfig)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)

    def validate(self) -> "CellConfig":
        """Raise ConfigError naming the first bad value; return self."""
        if self.seed < 0:
            raise ConfigError(f"the seed must be a non-negative integer, got {self.seed}")
        check_belt_speed(self.conveyor.speed_mps)
        cam = self.camera
        if not (16 <= cam.width_px <= 4096 and 16 <= cam.height_px <= 4096):
            raise ConfigError(f"camera size {cam.width_px}x{cam.height_px} px is out of range (16..4096)")
        if not 5.0 <= cam.fovy_deg <= 120.0:
            raise ConfigError(f"camera fovy {cam.fovy_deg} deg is out of range (5..120)")
        if cam.depth_noise_std_m < 0 or not 0 <= cam.missing_depth_fraction < 1:
            raise ConfigError("depth noise must be >= 0 m and the missing-depth fraction in [0, 1)")
        sp = self.spawner
        if sp.clutter not in CLUTTER_LEVELS:
            raise ConfigError(f"unknown clutter level {sp.clutter!r}; choose one of {', '.join(CLUTTER_LEVELS)}")
        if sp.arrival_rate_per_s <= 0:
            raise ConfigError(f"arrival rate must be > 0 objects/s, got {sp.arrival_rate_per_s}")
        if sp.pool_per_category < 1:
            raise ConfigError(f"pool_per_category must be >= 1, got {sp.pool_per_category}")
        if sp.category_mix is not None:
            for cat, w in sp.category_mix.items():
                if cat not in CATEGORIES:
                    raise ConfigError(f"unknown category {cat!r} in the category mix; valid: {', '.join(CATEGORIES)}")
                if w < 0:
                    raise ConfigError(f"category weight for {cat!r} must be >= 0, got {w}")
            if sum(sp.category_mix.values()) <= 0:
                raise ConfigError("the category mix gives every category weight 0")
        if "reject" in self.bins.groups or "residue" in self.bins.groups:
            raise ConfigError("bin names 'reject' and 'residue' are reserved")
        if len(self.bins.groups) > 4:
            raise ConfigError(f"at most 4 sorting bins fit beside the arm, got {len(self.bins.groups)}")
        if self.bins.positions_xy_m is not None and len(self.bins.positions_xy_m) != len(self.bins.groups):
            raise ConfigError(f"{len(self.bins.positions_xy_m)} bin positions given for {len(self.bins.groups)} bins")
        for name, cats in self.bins.groups.items():
            for cat in cats:
                if cat not in CATEGORIES:
                    raise ConfigError(f"bin {name!r} lists unknown category {cat!r}; valid: {', '.join(CATEGORIES)}")
        return self


def check_belt_speed(speed_mps: float) -> float:
    """Return `speed_mps` if it is a valid belt speed, else raise ConfigError."""
    if not isinstance(speed_mps, (int, float)) or speed_mps != speed_mps:
        raise ConfigError(f"belt speed must be a number in m/s, got {speed_mps!r}")
    if speed_mps < 0:
        raise ConfigError(f"belt speed must not be negative (got {speed_mps} m/s); the belt runs downstream only, 0 to {MAX_BELT_SPEED_MPS} m/s")
    if speed_mps > MAX_BELT_SPEED_MPS:
        raise ConfigError(f"belt speed {speed_mps} m/s is above the maximum of {MAX_BELT_SPEED_MPS} m/s")
    return float(speed_mps)


def parse_category_mix(text: str | None) -> dict[str, float] | None:
    """'metal_can=2,paper_box=1' -> {'metal_can': 2.0, 'paper_box': 1.0}; None or '' -> None."""
    if not text:
        return None
    mix: dict[str, float] = {}
    for item in text.split(","):
        name, _, weight = item.partition("=")
        name = name.strip()
        try:
            mix[name] = float(weight) if weight else 1.0
        except ValueError:
            raise ConfigError(f"bad weight {weight!r} for {name!r} in the category mix (expected name=number)") from None
    return mix
