"""The browser view of the cell (viser): a live mirror of the MuJoCo scene, the camera's images with the
planner's overlays, stats and controls; recording and replay of episodes.

    python -m cell.run_episode --viewer [--port 8080] [--save-states DIR]
    python -m cell.replay DIR

Modules without viser (usable headless): `scene_geometry` (what is drawn, poses per frame), `overlays`
(camera images with boxes and grasp rectangles), `camera_feed`, `pick_view`, `stats`, `episode_view`,
`recording`. With viser: `scene_mirror`, `markers`, `panels`, `controls`, `server`, `live`.
Nothing here is imported by a headless run unless it records states.
"""
