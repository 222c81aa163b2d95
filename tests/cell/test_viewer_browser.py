"""The browser view in a real browser (headless Chromium driven by Playwright): the stats appear, Pause
stops the simulated clock, the 3D canvas is drawn and shows the belt, and two browsers can come and go
while the episode runs."""

import re
import shutil
import threading
import time

import numpy as np
import pytest

from cell.api import CellConfig, EpisodeConfig
from tests.cell.waiting import wait_until

CHROMIUM = shutil.which("chromium")
CHROMIUM_ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"]
VIEWPORT = {"width": 1024, "height": 640}
"""Small enough for software WebGL (SwiftShader) to keep up on two cores."""


@pytest.fixture(scope="module")
def live():
    """A live episode in real time, its view on a free port, and a headless Chromium showing it."""
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (Debian: apt-get install -y chromium); .ci/run installs it")
    sync_api = pytest.importorskip("playwright.sync_api")
    from cell.viewer.live import LiveSession

    session = LiveSession(CellConfig(seed=0), EpisodeConfig(planner="oracle", objects=None, duration_s=600.0), port=0)
    stop = threading.Event()
    thread = threading.Thread(target=session.run, kwargs={"stop": stop})
    thread.start()
    pw = sync_api.sync_playwright().start()
    try:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        page = open_page(session, browser)
        yield session, pw, page
        browser.close()
    finally:
        pw.stop()
        stop.set()
        thread.join(timeout=30)
    assert session.error is None


@pytest.fixture(autouse=True)
def running_after(live):
    """The tests share one episode: one that fails while it is paused must not leave it paused for the next."""
    yield
    session = live[0]
    if session.requests.paused:
        session.requests.toggle_pause()


def open_page(session, browser):
    page = browser.new_context(viewport=VIEWPORT).new_page()
    page.goto(session.view.url)
    page.get_by_text("sim time:").wait_for(timeout=90_000)
    return page


def page_sim_time_s(page) -> float:
    text = page.get_by_text("sim time:").inner_text()
    return float(re.search(r"sim time: ([0-9.]+) s", text).group(1))


def test_the_stats_appear_and_pause_stops_the_simulated_clock(live):
    session, _, page = live
    wait_until(lambda: session.view.clients() >= 1, 30, "the browser to register as a client")
    assert "attempts:" in page.get_by_text("sim time:").inner_text()
    t0 = page_sim_time_s(page)
    wait_until(lambda: page_sim_time_s(page) > t0 + 0.5, 30, "the clock to run")
    page.get_by_role("button", name="Pause").click()
    wait_until(lambda: session.requests.paused, 30, "the click to reach the session")
    wait_until(lambda: "paused" in page.get_by_text("sim time:").inner_text(), 30, "the paused status")
    t_page, t_sim = page_sim_time_s(page), session.episode.cell.time_s
    time.sleep(1.5)
    assert page_sim_time_s(page) == t_page
    assert session.episode.cell.time_s == t_sim
    page.get_by_role("button", name="Resume").click()
    wait_until(lambda: page_sim_time_s(page) > t_page + 0.3, 30, "the clock to run again")


def test_the_3d_view_is_drawn_and_a_server_side_render_shows_the_belt(live):
    from PIL import Image
    import io

    session, _, page = live
    shot = np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB")).astype(float)
    canvas = shot[180:620, 20:600]  # the 3D view, left of the panel and below the notification corner
    assert canvas.std() > 15, "the 3D canvas is blank"
    assert len(np.unique((canvas // 16).reshape(-1, 3), axis=0)) > 20
    client = next(iter(session.view.server.get_clients().values()))
    # Straight down from 2 m above (-0.3, 0): image +u is world +x, +v is world -y; the belt (0.44 m wide,
    # y = -0.22..0.22) fills the middle rows, the top rows are floor beyond the belt (y > 0.28 m).
    img = client.get_render(240, 320, wxyz=(0.0, 1.0, 0.0, 0.0), position=(-0.3, 0.0, 2.0), fov=np.deg2rad(40.0),
                            timeout=60).astype(float)
    belt = np.median(img[105:135, 10:200].reshape(-1, 3), axis=0)
    floor = np.median(img[5:35, 10:200].reshape(-1, 3), axis=0)
    assert belt.max() < 120 and belt.max() - belt.min() < 30, f"the belt is not dark grey: {belt}"
    assert floor.mean() > belt.mean() + 40, f"belt {belt} not darker than the floor {floor}"


def test_a_second_browser_joins_and_the_first_one_leaves_mid_episode(live):
    session, pw, first = live
    other = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)  # a browser of its own
    second = open_page(session, other)
    wait_until(lambda: session.view.clients() >= 2, 30, "two clients")
    first.context.close()  # a browser disconnects mid-episode
    wait_until(lambda: session.view.clients() == 1, 30, "the first client to leave")
    t0 = page_sim_time_s(second)
    wait_until(lambda: page_sim_time_s(second) > t0 + 0.5, 30, "the remaining browser to see the clock run")
    other.close()
    assert session.error is None and not session.finished
