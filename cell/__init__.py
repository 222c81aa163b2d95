"""The waste-sorting cell: world, objects, camera, episode loop and CLIs."""

import os

# Render offscreen unless the user chose a GL backend; must happen before mujoco is imported.
os.environ.setdefault("MUJOCO_GL", "egl")
