"""plan.html: the bottle-on-mat plan as a self-contained meshcat page, built from the plan file
alone, with the plan's timeline, and rendered by headless Chromium into a picture that is not
just the background."""

import copy
import json
import re
import shutil
import subprocess

import numpy as np
import pytest
from PIL import Image

from lgp.plan_file import load_plan, save_plan
from lgp.planner import PlannerConfig, solve
from lgp.viewer import HOLD_S, ViewerError, plan_html, write_plan_html
from problems import bottle

CHROMIUM = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome") if shutil.which(n)), None)
NAMESPACE_URLS = {"http://www.w3.org/1999/xhtml"}
"""URL-like strings the embedded viewer bundle carries as XML namespaces, never fetched."""


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    problem, config = bottle.problem(bottle_on="mat", arms=1), PlannerConfig()
    path = save_plan(tmp_path_factory.mktemp("viewer") / "plan.json", problem, solve(problem, config), config)
    doc = load_plan(path)
    return doc, write_plan_html(doc, path.with_name("plan.html"))


def _scene_info(text: str) -> dict:
    match = re.search(r'<script id="plan-scene" type="application/json">(.*?)</script>', text, re.S)
    assert match, "the page carries no plan-scene summary"
    return json.loads(match.group(1))


def test_page_is_self_contained_and_names_the_scene(page):
    doc, path = page
    text = path.read_text(encoding="utf-8")
    assert not re.search(r"""<(script|link|img|iframe)[^>]+(src|href)\s*=""", text, re.I), "page loads a file"
    assert set(re.findall(r"https?://[^\s\"'<>)]+", text)) <= NAMESPACE_URLS
    assert "fetch(" not in text.split("<script>", 2)[-1], "scene commands must be inline, not fetched"
    for name in ("bottle", "tool", "arm0", "table", "mat", "grasp_twist"):
        assert name in text
    assert path.stat().st_size < 5e6


def test_timeline_follows_the_plan(page):
    doc, path = page
    steps = _scene_info(path.read_text(encoding="utf-8"))["steps"]
    assert [s["action"] for s in steps] == [s["action"] for s in doc["steps"]]
    for shown, step in zip(steps, doc["steps"], strict=True):
        if step["trajectory"] is not None:
            expected = step["trajectory"]["duration_s"]
        elif step["controller"] is not None:
            expected = step["controller"]["duration_s"]
        else:
            expected = HOLD_S
        assert shown["t1"] - shown["t0"] == pytest.approx(expected)
    assert all(a["t1"] == pytest.approx(b["t0"]) for a, b in zip(steps, steps[1:], strict=False))


def test_unknown_joint_is_refused_in_one_line(page):
    doc = copy.deepcopy(page[0])
    doc["arms"][0]["joint_names"][2] = "elbow"
    with pytest.raises(ViewerError, match="arm0: the Panda URDF has no joint or frame 'elbow'"):
        plan_html(doc)


def test_page_renders_in_headless_chromium(page, tmp_path):
    if CHROMIUM is None:
        pytest.skip("no chromium binary on PATH (Debian: apt-get install chromium)")
    doc, path = page
    twist = next(s for s in _scene_info(path.read_text(encoding="utf-8"))["steps"] if "twist" in s["action"])
    shot = tmp_path / "plan.png"
    command = [CHROMIUM, "--headless=new", "--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
               "--hide-scrollbars", f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={shot}",
               "--window-size=1200,800", f"{path.resolve().as_uri()}#t={0.5 * (twist['t0'] + twist['t1']):.2f}"]
    subprocess.run(command, capture_output=True, timeout=45, check=False)
    assert shot.is_file(), "chromium wrote no screenshot"
    rgb = np.asarray(Image.open(shot).convert("RGB"), dtype=float)
    assert rgb.shape == (800, 1200, 3)
    rgb = rgb[:, 520:]  # right of the plan's text panel (at most 42 % of the width)
    pixels = rgb.mean(axis=2)
    # meshcat's background is a vertical gradient, uniform along each row: the scene is what
    # differs from its row's median
    scene = np.abs(pixels - np.median(pixels, axis=1, keepdims=True)) > 25
    assert scene.mean() > 0.10, f"only {scene.mean():.1%} of the picture differs from the background"
    assert pixels.std() > 20
    red = (rgb[..., 0] > 170) & (rgb[..., 1] < 90) & (rgb[..., 2] < 90)
    assert red.sum() > 50, "the twist's force arrow is not drawn"
