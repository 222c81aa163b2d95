"""The browser view without a browser: it leaves episodes unchanged, records and replays them, draws
grasps where the objects are, survives dropped connections and refuses user mistakes in one line."""

import json
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from cell.api import CellConfig, EpisodeConfig, run_episode
from cell.grasp import WorldGrasp
from cell.planners import make_planner
from cell.planners.base import Detection, PlanOutput
from cell.viewer.overlays import CHOSEN_RGB, GraspOverlay, compose_camera_images, grasp_world_corners, category_rgb
from cell.waste import CATEGORIES
from cell.world import build_cell
from perception.camera_geometry import project_points
from tests.cell.waiting import wait_until

DURATION_S = 12.0


def _summary_numbers(s) -> dict:
    d = s.to_dict()
    for k in ("wall_seconds", "real_time_factor", "planner_ms_median", "timing_ms_median"):
        d.pop(k)
    return d


def _busy_cell() -> CellConfig:
    cfg = CellConfig(seed=2)
    cfg.spawner.arrival_rate_per_s = 0.6
    cfg.conveyor.speed_mps = 0.15
    return cfg


@pytest.fixture(scope="module")
def watched(tmp_path_factory):
    """The same episode headless and live in the view (as fast as possible) while recording it."""
    from cell.viewer.live import LiveSession

    tmp = tmp_path_factory.mktemp("watched")
    cfg = EpisodeConfig(planner="oracle", objects=None, duration_s=DURATION_S, targets=CATEGORIES)
    headless = run_episode(_busy_cell(), cfg, out_dir=tmp / "headless")
    session = LiveSession(_busy_cell(), cfg, port=0, pacing="as fast as possible", out_dir=tmp / "live",
                          save_states=tmp / "states")
    session.run(until_finished=True)
    return headless, session, tmp


def test_watching_and_recording_an_episode_does_not_change_its_results(watched):
    headless, session, tmp = watched
    assert headless.attempts >= 1
    assert _summary_numbers(session.summary) == _summary_numbers(headless)
    assert (tmp / "live" / "events.jsonl").read_text() == (tmp / "headless" / "events.jsonl").read_text()
    assert json.loads((tmp / "live" / "summary.json").read_text())["attempts"] == headless.attempts
    assert len(session.frame_ms) > 0


def test_a_recording_holds_20_frames_per_second_and_the_episodes_counts(watched):
    from cell.viewer.recording import Recording

    headless, _, tmp = watched
    rec = Recording.open(tmp / "states")
    assert rec.meta["complete"] and rec.meta["seed"] == 2
    assert rec.duration_s == pytest.approx(headless.sim_seconds, abs=0.01)
    assert len(rec) == pytest.approx(20 * headless.sim_seconds, rel=0.02)
    assert np.allclose(np.diff(rec.times_s)[:-1], 0.05)  # and a last frame when the episode ended
    last = rec.stats_at(rec.duration_s)
    assert (last.attempts, last.grasp_successes, last.placed, last.sorted_correct) == (
        headless.attempts, headless.grasp_successes, headless.placed, headless.sorted_correct)
    # Objects in the cell move with the belt between frames; parked ones are not drawn.
    i = rec.frame_index(5.0)
    a, b = rec.poses(i), rec.poses(i + 10)
    on_belt = a.slot_active & b.slot_active & (a.slot_position_m[:, 2] > 0.7)
    assert on_belt.any()
    assert rec.images_at(rec.duration_s)[1].rgb.shape == (240, 320, 3)
    assert rec.pick_at(rec.duration_s)[0] >= 1


def test_a_recording_replays_in_the_view_with_scrubbing_and_pause(watched):
    from cell.replay import ReplaySession
    from cell.viewer.recording import Recording

    _, _, tmp = watched
    session = ReplaySession(Recording.open(tmp / "states"), port=0, speed=4.0)
    try:
        session.requests.set("seek_s", 6.0)
        session.tick()
        assert session.time_s == pytest.approx(6.0)
        session.requests.toggle_pause()
        session.tick()
        session.tick()
        assert session.time_s == pytest.approx(6.0)  # paused: the clock stands
        session.requests.toggle_pause()
        session.tick()
        session.tick()
        assert session.time_s > 6.0
        session.requests.set("seek_s", 1e6)
        session.tick()
        assert session.time_s == pytest.approx(session.recording.duration_s)
        session.tick()  # playing on at the end starts over
        assert session.time_s < 1.0
    finally:
        session.view.close()


def _error(capsys, main, *args) -> str:
    with pytest.raises(SystemExit) as exc:
        main(list(args))
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


def test_replay_refuses_a_missing_or_foreign_directory_in_one_line(capsys, tmp_path):
    from cell.replay import main

    assert "does not exist" in _error(capsys, main, str(tmp_path / "nope"))
    (tmp_path / "notes.txt").write_text("hello")
    assert "no recording" in _error(capsys, main, str(tmp_path))
    (tmp_path / "meta.json").write_text("{broken")
    assert "not a readable recording" in _error(capsys, main, str(tmp_path))


def test_saving_states_into_a_directory_of_other_files_is_refused(capsys, tmp_path):
    from cell.run_episode import main

    (tmp_path / "notes.txt").write_text("hello")
    err = _error(capsys, main, "--save-states", str(tmp_path), "--duration", "0.5", "--out", str(tmp_path / "o"))
    assert "not empty" in err


def test_a_port_in_use_is_refused_in_one_line(capsys, tmp_path):
    from cell.run_episode import main

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        err = _error(capsys, main, "--viewer", "--port", str(port), "--duration", "1", "--out", str(tmp_path))
    assert f"port {port} is in use" in err


def test_headless_runs_never_import_viser(tmp_path):
    code = ("import sys; from cell.run_episode import main; "
            f"main(['--duration', '1', '--quiet', '--out', {str(tmp_path / 'o')!r}, '--save-states', {str(tmp_path / 's')!r}]); "
            "assert 'viser' not in sys.modules, 'viser was imported'")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert (tmp_path / "s" / "poses.npz").exists()


def test_the_oracles_grasp_rectangle_is_drawn_on_its_object_in_the_camera_image():
    cfg = CellConfig(seed=4)
    cfg.randomization.camera_jitter_m = 0.0
    cell = build_cell(cfg)
    try:
        cell.populate_view(4)
        cell.settle(0.5)
        planner = make_planner("oracle")
        plan = planner.plan(cell, targets=tuple(s.category for s in cell.pool.active_slots()))
        grasps = [g for g in plan.grasps if "no_grasp" not in g.info]
        assert grasps
        obs = cell.observe()
        for g in grasps:  # the rectangle's centre, projected, lies on the grasped object's pixels
            corners = grasp_world_corners(g, time_s=obs.time_s, belt_velocity_mps=np.zeros(3))
            uv, _ = project_points(corners.mean(axis=0), obs.intrinsics, obs.extrinsics)
            u, v = np.round(uv[0]).astype(int)
            assert obs.instance_id[v, u] == g.object_id
        from cell.viewer.camera_feed import CameraFeed

        feed = CameraFeed(cell.model, cfg.camera)
        frame = feed.capture(cell.model, cell.data)
        feed.close()
        chosen = grasps[0]
        images = compose_camera_images(frame, GraspOverlay(plan, chosen, np.zeros(3), (cfg.camera.width_px, cfg.camera.height_px)))
        corners = grasp_world_corners(chosen, time_s=frame.time_s, belt_velocity_mps=np.zeros(3))
        uv, _ = project_points(corners, frame.intrinsics, frame.extrinsics)
        lo, hi = np.floor(uv.min(axis=0)).astype(int) - 2, np.ceil(uv.max(axis=0)).astype(int) + 3
        patch = images.rgb[lo[1]:hi[1], lo[0]:hi[0]].reshape(-1, 3).astype(int)
        assert np.any(np.all(np.abs(patch - CHOSEN_RGB) < 3, axis=1)), "no chosen-grasp colour around the grasp"
        assert images.quality is None and images.depth.shape == frame.rgb.shape
    finally:
        cell.close()


def test_a_planners_quality_map_boxes_and_image_rectangles_are_drawn_where_it_says():
    from cell.camera import Observation
    from perception.camera_geometry import CameraExtrinsics, CameraIntrinsics

    w, h = 320, 240
    k = CameraIntrinsics.from_fovy(fovy_deg=45.0, width_px=w, height_px=h)
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[2, 3] = 1.5
    frame = Observation(1.0, np.full((h, w, 3), 90, np.uint8), np.full((h, w), 0.8, np.float32),
                        np.full((h, w), -1, np.int32), np.zeros((h, w), np.uint8), k, CameraExtrinsics(T))
    grasp = WorldGrasp(np.zeros(3), 0.0, 0.03, 0.9, "metal_can", 1.0, 7, image_rect=(480.0, 240.0, 0.0, 80.0, 30.0))
    plan = PlanOutput([grasp], quality_map=np.ones((50, 50)), quality_map_box_px=(0.0, 0.0, 319.0, 239.0),
                      detections=[Detection((100.0, 300.0, 200.0, 400.0), "metal_can", 0.9)])
    # Planner pixels are of a 640 x 480 camera; the view shows 320 x 240.
    images = compose_camera_images(frame, GraspOverlay(plan, grasp, np.zeros(3), (640, 480)))
    q = images.quality
    assert q[10:110, 10:150].min() > 0 and q[130:, 170:].max() == 0  # the map covers its box only
    def painted(colour, rows, cols):
        return np.all(images.rgb[rows, cols] == np.array(colour), axis=-1)

    # The box (100..200, 300..400) of the 640 x 480 camera is at (50..100, 150..200) in the view.
    assert painted(category_rgb("metal_can"), slice(148, 153), slice(55, 95)).all(axis=1).any()
    assert not painted(category_rgb("metal_can"), slice(0, 140), slice(0, 320)).any()
    # The rectangle: centre (240, 120), 40 px open along u, 15 px of jaw along v.
    chosen = painted(CHOSEN_RGB, slice(0, 240), slice(0, 320))
    v, u = np.nonzero(chosen)
    assert len(u) > 50 and 216 <= u.min() and u.max() <= 263 and 109 <= v.min() and v.max() <= 130


def test_a_browser_connection_that_drops_mid_episode_stops_nothing_and_the_planner_can_be_switched():
    from websockets.sync.client import connect

    import viser
    from cell.viewer.live import LiveSession

    session = LiveSession(CellConfig(seed=1), EpisodeConfig(planner="oracle", objects=None, duration_s=600.0), port=0)
    stop = threading.Event()
    thread = threading.Thread(target=session.run, kwargs={"stop": stop})
    thread.start()
    try:
        url = f"ws://127.0.0.1:{session.view.port}"
        # The first steps render the camera and plan for the first time: wait for the clock to run.
        wait_until(lambda: session.episode.cell.time_s > 0.5, 60, "the episode's clock to start")
        for _ in range(2):  # connect, take the scene, drop without a goodbye
            ws = connect(url, subprotocols=[f"viser-v{viser.__version__}"], open_timeout=20, max_size=None)
            ws.recv(timeout=20)
            ws.socket.close()
            t0 = session.episode.cell.time_s
            wait_until(lambda: session.episode.cell.time_s > t0 + 0.3, 20,
                       "the episode's clock to run on after a browser dropped")
        session.requests.set("planner", "cegrnet")
        deadline = time.time() + 30
        while "planner `cegrnet`" not in session.controls.message and time.time() < deadline:
            time.sleep(0.05)
        assert session.episode.planner.name == "cegrnet"
        assert "planner `cegrnet`" in session.controls.message
    finally:
        stop.set()
        thread.join(timeout=30)
    assert session.error is None
