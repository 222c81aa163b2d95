"""The 13 waste categories of the cell and their realistic physical ranges.

Names and order follow the CE-GR-NET dataset (13 subcategories). Class id of a category for the
perception maps is its index in `CATEGORIES` plus one (0 is background).

All lengths are metres, masses kilograms, colours 8-bit sRGB. Sizes are outer dimensions of the object as
it is thrown away (empty containers, used tape rolls). Sizes of the pick targets are bounded so that in
every rest pose some horizontal width is at most `PICK_TARGET_MAX_WIDTH_M` (the 85 mm gripper closes on
it with 5 mm to spare). The other categories are sized so that nearly all of them fit the gripper too
(small mugs, children's shoes, narrow tape rolls, hand-sized foam and toys), so that `--targets all`
can pick everything: the cell models a line sorting small household waste.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

from cell.waste.errors import UnknownCategoryError
from robots import MAX_OPENING_M

CATEGORIES: tuple[str, ...] = (
    "plastic_bottle",
    "plastic_container",
    "paper_box",
    "paper_cup",
    "metal_can",
    "glass_bottle",
    "glass_cup",
    "ceramic_cup",
    "wood",
    "foam",
    "tape",
    "shoe",
    "toy",
)

# Recyclable categories that the cell picks by default.
PICK_TARGET_CATEGORIES: tuple[str, ...] = CATEGORIES[:7]

# Category of user meshes that belong to none of the 13 classes.
OTHER_CATEGORY = "other"

GRIPPER_MAX_OPENING_M = MAX_OPENING_M  # the robot's gripper (85 mm)
PICK_TARGET_MAX_WIDTH_M = 0.080

# Rest-pose names. "stable" means: found from the convex hull of the object (see `stable_poses`).
REST_POSES = ("upright", "lying", "flat", "on_side", "on_end", "on_edge", "stable")

RGB = tuple[int, int, int]
Range = tuple[float, float]


@dataclass(frozen=True)
class CategoryProperties:
    """Realistic ranges of one waste category.

    Attributes:
        name: category name (one of `CATEGORIES`).
        material: main material, for documentation and colour choice.
        pick_target: True for recyclables the cell picks by default.
        hollow: True where the object is concave with an open cavity or a through hole (cups, tubs,
            tape rolls). Its collision geometry is a set of wall primitives, never the hull of the mesh.
        size_ranges_m: named outer dimensions (metres), each a (low, high) range sampled uniformly.
        mass_range_kg: (low, high) mass of the object; larger samples get heavier masses.
        sliding_friction_range: (low, high) sliding friction coefficient of the object surface.
        palette_rgb: body colours to pick from.
        rest_poses: pose names the object is spawned in (see `REST_POSES`).
        label_probability: chance of a printed label / print (bottles, cans, boxes).
        soiling_probability: chance of dirt blotches in the texture.
        opacity: alpha of the visual (glass is translucent).
    """

    name: str
    material: str
    pick_target: bool
    hollow: bool
    size_ranges_m: Mapping[str, Range]
    mass_range_kg: Range
    sliding_friction_range: Range
    palette_rgb: tuple[RGB, ...]
    rest_poses: tuple[str, ...]
    label_probability: float
    soiling_probability: float
    opacity: float = 1.0

    @property
    def typical_mass_kg(self) -> float:
        """Middle of the mass range (default mass of user meshes of this category)."""
        return 0.5 * (self.mass_range_kg[0] + self.mass_range_kg[1])

    @property
    def typical_sliding_friction(self) -> float:
        """Middle of the sliding friction range."""
        return 0.5 * (self.sliding_friction_range[0] + self.sliding_friction_range[1])


def _props(name: str, *, sizes: dict[str, Range], **kwargs) -> CategoryProperties:
    return CategoryProperties(name=name, size_ranges_m=MappingProxyType(dict(sizes)), **kwargs)


_PROPERTIES: dict[str, CategoryProperties] = {
    p.name: p
    for p in (
        _props(
            "plastic_bottle",
            material="PET / HDPE",
            pick_target=True,
            hollow=False,  # closed by its cap: collides as its (faceted) hull
            sizes={"body_radius": (0.028, 0.037), "height": (0.15, 0.32), "neck_radius": (0.0125, 0.0145)},
            mass_range_kg=(0.012, 0.045),
            sliding_friction_range=(0.30, 0.50),
            palette_rgb=((205, 225, 235), (120, 190, 120), (90, 150, 210), (235, 235, 235), (200, 60, 50)),
            rest_poses=("upright", "lying"),
            label_probability=0.85,
            soiling_probability=0.3,
            opacity=0.85,
        ),
        _props(
            "plastic_container",
            material="PP / PS",
            pick_target=True,
            hollow=True,  # open tub or tray
            sizes={
                "top_half_width": (0.030, 0.036),  # plus a 1.5-3 mm rim flange
                "top_half_length": (0.030, 0.085),
                "height": (0.030, 0.080),
                "taper": (0.002, 0.008),
            },
            mass_range_kg=(0.008, 0.040),
            sliding_friction_range=(0.30, 0.50),
            palette_rgb=((240, 240, 235), (30, 30, 30), (200, 220, 240), (230, 200, 60), (180, 60, 60)),
            rest_poses=("upright",),
            label_probability=0.4,
            soiling_probability=0.5,
        ),
        _props(
            "paper_box",
            material="cardboard",
            pick_target=True,
            hollow=False,  # closed box
            sizes={"length": (0.08, 0.22), "width": (0.040, 0.078), "height": (0.020, 0.070)},
            mass_range_kg=(0.015, 0.080),
            sliding_friction_range=(0.40, 0.60),
            palette_rgb=((190, 150, 100), (235, 230, 220), (200, 40, 40), (40, 90, 160), (240, 200, 60)),
            rest_poses=("flat", "on_side", "on_end"),
            label_probability=1.0,
            soiling_probability=0.35,
        ),
        _props(
            "paper_cup",
            material="coated paper",
            pick_target=True,
            hollow=True,  # open top
            sizes={"top_radius": (0.030, 0.038), "bottom_ratio": (0.65, 0.80), "height": (0.070, 0.120)},
            mass_range_kg=(0.007, 0.016),
            sliding_friction_range=(0.40, 0.60),
            palette_rgb=((245, 245, 240), (150, 100, 60), (200, 40, 40), (40, 120, 80), (30, 30, 30)),
            rest_poses=("upright", "lying"),
            label_probability=0.7,
            soiling_probability=0.5,
        ),
        _props(
            "metal_can",
            material="aluminium / steel",
            pick_target=True,
            hollow=False,  # closed can: faceted hull
            sizes={"radius": (0.026, 0.033), "height": (0.090, 0.125)},
            mass_range_kg=(0.015, 0.040),
            sliding_friction_range=(0.30, 0.45),
            palette_rgb=((200, 30, 40), (20, 60, 160), (40, 40, 40), (230, 230, 230), (40, 150, 60), (240, 190, 30)),
            rest_poses=("upright", "lying"),
            label_probability=1.0,
            soiling_probability=0.25,
        ),
        _props(
            "glass_bottle",
            material="soda-lime glass",
            pick_target=True,
            hollow=False,  # closed (or narrow neck): faceted hull
            sizes={"body_radius": (0.028, 0.036), "height": (0.18, 0.30), "neck_radius": (0.011, 0.014)},
            mass_range_kg=(0.20, 0.40),
            sliding_friction_range=(0.25, 0.40),
            palette_rgb=((60, 110, 50), (110, 60, 20), (200, 220, 215), (40, 80, 60)),
            rest_poses=("upright", "lying"),
            label_probability=0.7,
            soiling_probability=0.2,
            opacity=0.7,
        ),
        _props(
            "glass_cup",
            material="soda-lime glass",
            pick_target=True,
            hollow=True,  # drinking glass, open top
            sizes={"top_radius": (0.030, 0.038), "bottom_ratio": (0.80, 0.95), "height": (0.070, 0.130),
                   "base_thickness": (0.008, 0.015)},
            mass_range_kg=(0.15, 0.35),
            sliding_friction_range=(0.25, 0.40),
            palette_rgb=((215, 230, 230), (190, 215, 200), (210, 210, 230)),
            rest_poses=("upright", "lying"),
            label_probability=0.0,
            soiling_probability=0.2,
            opacity=0.6,
        ),
        _props(
            "ceramic_cup",
            material="stoneware / porcelain",
            pick_target=False,
            hollow=True,  # mug with a handle, open top
            sizes={"radius": (0.028, 0.036), "height": (0.065, 0.095), "handle_span": (0.025, 0.038)},
            mass_range_kg=(0.12, 0.30),
            sliding_friction_range=(0.35, 0.50),
            palette_rgb=((245, 245, 240), (30, 60, 120), (180, 40, 40), (60, 60, 60), (230, 180, 60)),
            rest_poses=("upright", "lying"),
            label_probability=0.3,
            soiling_probability=0.4,
        ),
        _props(
            "wood",
            material="wood",
            pick_target=False,
            hollow=False,
            sizes={"length": (0.05, 0.30), "width": (0.015, 0.080), "thickness": (0.006, 0.040)},
            mass_range_kg=(0.005, 0.180),
            sliding_friction_range=(0.40, 0.60),
            palette_rgb=((190, 150, 100), (160, 110, 60), (215, 185, 140), (120, 80, 50)),
            rest_poses=("flat", "on_side", "on_end"),
            label_probability=0.0,
            soiling_probability=0.4,
        ),
        _props(
            "foam",
            material="expanded polystyrene",
            pick_target=False,
            hollow=False,
            sizes={"size": (0.035, 0.076)},
            # Dense packaging foam; lighter chips get squeezed into the belt under heavy objects
            # by MuJoCo's mass-scaled soft contacts.
            mass_range_kg=(0.006, 0.015),
            sliding_friction_range=(0.50, 0.80),
            palette_rgb=((245, 245, 240), (235, 235, 225), (225, 230, 235)),
            rest_poses=("stable",),
            label_probability=0.0,
            soiling_probability=0.5,
        ),
        _props(
            "tape",
            material="adhesive tape on a cardboard core",
            pick_target=False,
            hollow=True,  # annulus with a through hole
            sizes={"inner_radius": (0.012, 0.026), "roll_thickness": (0.005, 0.012), "width": (0.012, 0.050)},
            mass_range_kg=(0.010, 0.120),
            sliding_friction_range=(0.40, 0.70),
            palette_rgb=((200, 170, 120), (230, 225, 200), (90, 70, 50), (40, 40, 40), (200, 200, 190)),
            rest_poses=("flat",),  # a roll on its edge rolls away like a wheel
            label_probability=0.0,
            soiling_probability=0.3,
        ),
        _props(
            "shoe",
            material="leather / textile / rubber sole",
            pick_target=False,
            hollow=False,  # modelled closed (no foot opening)
            sizes={"length": (0.16, 0.24), "width": (0.058, 0.070), "height": (0.050, 0.066)},
            mass_range_kg=(0.15, 0.40),
            sliding_friction_range=(0.60, 0.90),
            palette_rgb=((30, 30, 30), (240, 240, 240), (120, 70, 40), (40, 60, 120), (160, 30, 30)),
            rest_poses=("stable",),
            label_probability=0.0,
            soiling_probability=0.6,
        ),
        _props(
            "toy",
            material="plastic",
            pick_target=False,
            hollow=False,  # a union of convex pieces (concave overall, collides piece by piece)
            sizes={"size": (0.05, 0.09)},
            mass_range_kg=(0.020, 0.150),
            sliding_friction_range=(0.35, 0.60),
            palette_rgb=((230, 40, 40), (40, 90, 220), (250, 210, 30), (40, 170, 70), (250, 130, 30),
                         (160, 60, 180)),
            rest_poses=("stable",),
            label_probability=0.0,
            soiling_probability=0.3,
        ),
    )
}

assert tuple(_PROPERTIES) == CATEGORIES

# Concave categories with an open cavity or a through hole: they collide as wall primitives.
HOLLOW_CATEGORIES: tuple[str, ...] = tuple(c for c in CATEGORIES if _PROPERTIES[c].hollow)


def validate_category(name: str, *, allow_other: bool = False) -> str:
    """Return `name` if it is a waste category, else raise `UnknownCategoryError` listing the valid names."""
    if name in _PROPERTIES or (allow_other and name == OTHER_CATEGORY):
        return name
    valid = ", ".join(CATEGORIES + ((OTHER_CATEGORY,) if allow_other else ()))
    raise UnknownCategoryError(f"unknown waste category {name!r}; valid categories: {valid}")


def category_properties(name: str) -> CategoryProperties:
    """The `CategoryProperties` of category `name` (raises `UnknownCategoryError` if unknown)."""
    return _PROPERTIES[validate_category(name)]


def category_id(name: str) -> int:
    """Class id of `name` in the perception maps: 1..13 (0 is background)."""
    return CATEGORIES.index(validate_category(name)) + 1


def is_pick_target(name: str) -> bool:
    """True for the recyclable categories the cell picks by default."""
    return validate_category(name, allow_other=True) in PICK_TARGET_CATEGORIES
