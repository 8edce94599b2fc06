"""The HTML replay in a real browser: headless Chromium (Debian's `chromium` and
`chromium-driver`) through selenium, the page loaded from a file URL.

The page's own state (`window.replay.drawn`) is compared with the record after moving the
slider with the keyboard, and the canvas screenshot is checked where the record says the
robot, the humans and the plan are. Skips, saying why, only when selenium or no browser/driver
binary is found (CI installs them: see `.ci/run`). Override the binaries with CHROMIUM_BINARY and
CHROMEDRIVER.
"""

from __future__ import annotations

import io
import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
from crowdnav.viz.replay import write_replay

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
DRIVERS = ("chromedriver", "/usr/lib/chromium/chromedriver", "/usr/bin/chromedriver")
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--no-first-run", "--window-size=1300,1000")


def _find(env: str, names: tuple[str, ...]) -> str | None:
    if os.environ.get(env):
        return os.environ[env]
    for name in names:
        found = shutil.which(name) or (name if Path(name).is_file() else None)
        if found:
            return found
    return None


@pytest.fixture(scope="module")
def driver(tmp_path_factory):
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed "
                                    "(it is in the dev extra: pip install -e '.[dev]')")
    from selenium.webdriver.chrome.service import Service

    browser, chromedriver = _find("CHROMIUM_BINARY", BROWSERS), _find("CHROMEDRIVER", DRIVERS)
    if browser is None or chromedriver is None:
        pytest.skip(f"no headless browser: chromium binary {browser or 'not found'}, "
                    f"chromedriver {chromedriver or 'not found'} (Debian: apt-get install "
                    "chromium chromium-driver)")
    options = webdriver.ChromeOptions()
    options.binary_location = browser
    for flag in FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    drv = webdriver.Chrome(options=options, service=Service(chromedriver))
    drv.set_page_load_timeout(20)
    yield drv
    drv.quit()


def _open(driver, record, path: Path):
    driver.get(write_replay(record, path).resolve().as_uri())
    assert driver.execute_script("return typeof window.replay") == "object"
    return driver


def _state(driver) -> dict:
    return driver.execute_script(
        "const r = window.replay; return {step: r.step, drawn: r.drawn, playing: r.playing, "
        "speed: r.speed, canvas: r.canvasSize};")


def _move_slider_to(driver, k: int) -> None:
    """Like a user: focus the slider, Home, then k times the right arrow."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    slider = driver.find_element(By.ID, "slider")
    slider.send_keys(Keys.HOME + Keys.ARROW_RIGHT * k)


def _canvas_pixels(driver) -> np.ndarray:
    """(H, W, 3) RGB in [0, 1] of the canvas, resampled to CSS pixels."""
    import matplotlib.image as mpimg
    from selenium.webdriver.common.by import By

    png = driver.find_element(By.ID, "scene").screenshot_as_png
    rgb = mpimg.imread(io.BytesIO(png), format="png")[..., :3]
    w, h = driver.execute_script("return window.replay.canvasSize")
    ys = (np.arange(h) * rgb.shape[0] / h).astype(int)
    xs = (np.arange(w) * rgb.shape[1] / w).astype(int)
    return rgb[np.ix_(ys, xs)]


def _disc_mask(driver, shape, centre, radius: float, factor: float = 0.8) -> np.ndarray:
    """Canvas pixels within factor * radius (world m) of a world point."""
    cx, cy = driver.execute_script("return window.replay.toCanvas(arguments[0], arguments[1])",
                                   float(centre[0]), float(centre[1]))
    scale = driver.execute_script("const r = window.replay; "
                                  "return r.toCanvas(1, 0)[0] - r.toCanvas(0, 0)[0];")
    yy, xx = np.mgrid[: shape[0], : shape[1]]
    return (xx + 0.5 - cx) ** 2 + (yy + 0.5 - cy) ** 2 <= (factor * radius * scale) ** 2


def _yellow(px):
    return (px[..., 0] > 0.85) & (px[..., 1] > 0.7) & (px[..., 2] < 0.35)


def _grey(px):
    return (np.ptp(px, axis=-1) < 0.05) & (px[..., 0] > 0.55) & (px[..., 0] < 0.72)


def _blue(px):  # the plan's #1f5fd6
    return (px[..., 2] > 0.7) & (px[..., 0] < 0.3) & (px[..., 1] < 0.5)


def _green(px):  # predictions and the goal star, #1f9d3a
    return (px[..., 1] > 0.5) & (px[..., 0] < 0.3) & (px[..., 2] < 0.4)


def test_slider_steps_draw_the_recorded_positions(driver, annotated_record, tmp_path):
    rec = annotated_record
    _open(driver, rec, tmp_path / "replay.html")
    k0, last = rec.head_start_steps, rec.n_steps
    for k in (0, 3, k0 - 1, k0, k0 + 5, last - 1, last):
        _move_slider_to(driver, k)
        state = _state(driver)
        drawn = state["drawn"]
        assert state["step"] == drawn["step"] == k
        np.testing.assert_allclose(drawn["robot"], rec.robot_positions[k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(drawn["humans"], rec.human_positions[k], rtol=0, atol=1e-12)
        assert drawn["heading"] == pytest.approx(rec.robot_headings[k], abs=1e-12)
        assert drawn["time"] == pytest.approx(rec.times[k])
        assert drawn["headStart"] is (k < k0)
        assert ("head start" in drawn["clock"]) is (k < k0)
        assert drawn["clock"].startswith(f"t = {'−' if k < k0 else ''}{abs(rec.times[k]):.2f} s")
        plan = rec.plans[k] if k < last else None
        if plan is None:
            assert drawn["plan"] is None and drawn["predictions"] is None
            assert drawn["info"] == ""
        else:
            np.testing.assert_allclose(drawn["plan"], plan, rtol=0, atol=1e-12)
            np.testing.assert_allclose(drawn["predictions"], rec.predictions[k], rtol=0,
                                       atol=1e-12)
            assert drawn["info"] == f"decision {k + 1:.1f} ms · branch: solver · iterations: {k}"
    bad = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    assert not bad, bad


def _separated_humans(rec, k: int) -> list[int]:
    """Humans at state k whose disc touches neither another disc nor the robot's."""
    pos, radii = rec.human_positions[k], rec.human_radii
    out = []
    for j in range(rec.n_humans):
        others = [np.linalg.norm(pos[j] - pos[i]) > radii[j] + radii[i]
                  for i in range(rec.n_humans) if i != j]
        robot = np.linalg.norm(pos[j] - rec.robot_positions[k]) > radii[j] + rec.robot_radius
        if all(others) and robot:
            out.append(j)
    return out


def test_screenshot_shows_the_scene_where_the_record_says(driver, annotated_record, tmp_path):
    from selenium.webdriver.common.by import By

    rec = annotated_record
    _open(driver, rec, tmp_path / "replay.html")
    k = rec.head_start_steps + 4
    _move_slider_to(driver, k)
    px = _canvas_pixels(driver)
    colours = np.unique((px * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(colours) > 20, "canvas looks blank"
    assert np.mean(np.any(px < 0.9, axis=-1)) > 0.02, "almost nothing drawn"
    robot = _disc_mask(driver, px.shape, rec.robot_positions[k], rec.robot_radius)
    assert _yellow(px)[robot].mean() > 0.6
    near = _disc_mask(driver, px.shape, rec.robot_positions[k], rec.robot_radius, 1.15)
    assert not _yellow(px)[~near].any()  # the robot's yellow is there and nowhere else
    humans = _separated_humans(rec, k)
    assert humans, "choose a step where some human stands apart"
    for j in humans:
        disc = _disc_mask(driver, px.shape, rec.human_positions[k, j], rec.human_radii[j])
        assert _grey(px)[disc].mean() > 0.5, j
    assert _blue(px).sum() > 20  # the plan
    green_with_predictions = _green(px).sum()

    driver.find_element(By.ID, "show-plans").click()
    state = _state(driver)
    assert state["drawn"]["plan"] is None and state["drawn"]["predictions"] is not None
    assert _blue(_canvas_pixels(driver)).sum() == 0
    driver.find_element(By.ID, "show-predictions").click()
    assert _state(driver)["drawn"]["predictions"] is None
    assert _green(_canvas_pixels(driver)).sum() < green_with_predictions  # the star remains
    driver.find_element(By.ID, "show-plans").click()
    np.testing.assert_allclose(_state(driver)["drawn"]["plan"], rec.plans[k], atol=1e-12)
    assert _blue(_canvas_pixels(driver)).sum() > 20


def test_play_pause_and_speed(driver, annotated_record, tmp_path):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select, WebDriverWait

    _open(driver, annotated_record, tmp_path / "replay.html")
    Select(driver.find_element(By.ID, "speed")).select_by_value("4")
    assert _state(driver)["speed"] == 4
    play = driver.find_element(By.ID, "play")
    play.click()
    WebDriverWait(driver, 5).until(lambda d: _state(d)["step"] >= 3)
    play.click()
    paused = _state(driver)
    assert not paused["playing"] and play.text == "Play"
    time.sleep(0.3)
    assert _state(driver)["step"] == paused["step"] == paused["drawn"]["step"]
    # played to the end, it stops at the last state
    play.click()
    WebDriverWait(driver, 10).until(lambda d: not _state(d)["playing"])
    assert _state(driver)["step"] == annotated_record.n_steps


def test_record_without_plans_disables_the_toggles(driver, example_record, tmp_path):
    from selenium.webdriver.common.by import By

    _open(driver, example_record, tmp_path / "replay.html")
    for name in ("show-plans", "show-predictions"):
        box = driver.find_element(By.ID, name)
        assert not box.is_enabled() and not box.is_selected()
    k = example_record.n_steps - 2
    _move_slider_to(driver, k)
    drawn = _state(driver)["drawn"]
    assert drawn["plan"] is None and drawn["predictions"] is None
    np.testing.assert_allclose(drawn["robot"], example_record.robot_positions[k], atol=1e-12)
    assert "no MPC plans" in driver.find_element(By.ID, "note").text


@pytest.mark.slow
def test_a_planner_record_replays_with_its_plans(driver, tmp_path):
    """A real SICNav-p episode (about 10 s): its recorded plans and predictions are drawn, and
    its decision times and policy statistics shown."""
    from crowdnav.experiments import rollout
    from crowdnav.sim import CrowdNavEnv

    rec = rollout(CrowdNavEnv(humans=3, split="test"), "sicnav-p", 0, max_steps=20)
    _open(driver, rec, tmp_path / "replay.html")
    k = rec.head_start_steps + 3
    _move_slider_to(driver, k)
    drawn = _state(driver)["drawn"]
    np.testing.assert_allclose(drawn["robot"], rec.robot_positions[k], atol=1e-12)
    np.testing.assert_allclose(drawn["plan"], rec.plans[k], atol=1e-12)
    np.testing.assert_allclose(drawn["predictions"], rec.predictions[k], atol=1e-12)
    assert _blue(_canvas_pixels(driver)).sum() > 20
    assert drawn["info"].startswith("decision ") and "branch: " in drawn["info"]
