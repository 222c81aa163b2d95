"""Waste objects of the sorting cell: 13 procedural categories, user mesh catalogs, MuJoCo bodies.

    rng = np.random.default_rng(0)
    obj = make_waste_object("metal_can", rng)
    body = add_waste_body(spec, obj, name="obj0", pos_m=(0, 0, 0.1), quat_wxyz=obj.rest_quats_wxyz[0])
"""

from cell.waste.catalog import load_catalog
from cell.waste.categories import (
    CATEGORIES,
    GRIPPER_MAX_OPENING_M,
    HOLLOW_CATEGORIES,
    OTHER_CATEGORY,
    PICK_TARGET_CATEGORIES,
    PICK_TARGET_MAX_WIDTH_M,
    CategoryProperties,
    category_id,
    category_properties,
    is_pick_target,
)
from cell.waste.errors import CatalogError, ShapeError, UnknownCategoryError, WasteError
from cell.waste.mujoco_body import OBJECT_SOLREF, add_waste_body, spawn_height_m
from cell.waste.procedural import make_waste_object
from cell.waste.waste_object import CollisionPart, WasteObject

__all__ = [
    "CATEGORIES",
    "GRIPPER_MAX_OPENING_M",
    "HOLLOW_CATEGORIES",
    "OBJECT_SOLREF",
    "OTHER_CATEGORY",
    "PICK_TARGET_CATEGORIES",
    "PICK_TARGET_MAX_WIDTH_M",
    "CatalogError",
    "CategoryProperties",
    "CollisionPart",
    "ShapeError",
    "UnknownCategoryError",
    "WasteError",
    "WasteObject",
    "add_waste_body",
    "category_id",
    "category_properties",
    "is_pick_target",
    "load_catalog",
    "make_waste_object",
    "spawn_height_m",
]
