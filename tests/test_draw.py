"""Headless drawing writes a non-empty PNG."""

import matplotlib.image
import numpy as np
import pytest

from lgp.errors import ProblemError
from lgp.types import Cylinder
from robots.cell import make_cell
from robots.draw import draw_keyframes, draw_scene


@pytest.fixture(scope="module")
def cell():
    return make_cell(arms=2)


def test_draw_scene_writes_png(cell, tmp_path):
    T_world_bottle = np.eye(4)
    T_world_bottle[:3, 3] = [0.0, 0.0, 0.1]
    bottle = Cylinder("bottle", T_world_bottle, 0.04, 0.2)
    path = draw_scene(cell, {arm.name: arm.q_home for arm in cell.arms}, cell.obstacles, (bottle,),
                      tmp_path / "scene.png", title="home")
    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
    assert np.ptp(image[..., :3]) > 0.1  # not blank


def test_draw_keyframes_side_by_side(cell, tmp_path):
    home = {arm.name: arm.q_home for arm in cell.arms}
    path = draw_keyframes(cell, [home, {"arm0": cell.arms[0].q_home}], cell.obstacles, (),
                          tmp_path / "keyframes.png", titles=["both", "arm0"])
    image = matplotlib.image.imread(path)
    assert image.shape[1] > 1.5 * image.shape[0]
    with pytest.raises(ProblemError, match="unknown arms"):
        draw_keyframes(cell, [{"arm9": cell.arms[0].q_home}], (), (), tmp_path / "bad.png")
