"""Lights of the cell: two overhead lamps and a dim headlight; no shadows on the sensor camera."""

from __future__ import annotations

import mujoco

LAMP_NAMES = ("lamp_upstream", "lamp_downstream")
LAMP_DIFFUSE = (0.55, 0.55, 0.55)
LAMP_SPECULAR = (0.15, 0.15, 0.15)
HEADLIGHT_AMBIENT = (0.25, 0.25, 0.25)
HEADLIGHT_DIFFUSE = (0.25, 0.25, 0.25)


def add_lights(spec: mujoco.MjSpec, *, belt_top_z_m: float) -> None:
    for name, x in zip(LAMP_NAMES, (-0.6, 0.6)):
        spec.worldbody.add_light(
            name=name, pos=[x, 0.3, belt_top_z_m + 1.6], dir=[-0.3 * x, -0.15, -1.0],
            diffuse=list(LAMP_DIFFUSE), specular=list(LAMP_SPECULAR), castshadow=False,
        )
    hl = spec.visual.headlight
    hl.ambient = list(HEADLIGHT_AMBIENT)
    hl.diffuse = list(HEADLIGHT_DIFFUSE)
    hl.specular = [0.05, 0.05, 0.05]
