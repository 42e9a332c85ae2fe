"""sim/render.py refuses sizes and cameras the scene cannot give (issue 16), before any GL context."""

import pytest

from mjdetumble.sim.plant import Plant
from mjdetumble.sim.render import RenderError, cameras, check_view


@pytest.fixture(scope="module")
def plant():
    return Plant()


def test_the_scene_has_cameras(plant):
    assert {"overview", "side", "top"} <= set(cameras(plant.mj))


@pytest.mark.parametrize(
    "kw, pattern",
    [
        (dict(width=0), r"width must be an integer in \[1, "), (dict(width=100000), r"width must be an integer"),
        (dict(height=-1), r"height must be"), (dict(width=640.0), r"width must be an integer"),
        (dict(width=True), r"width must be an integer"), (dict(camera="nope"), r"unknown camera 'nope'"),
    ],
)
def test_bad_views_are_refused(plant, kw, pattern):
    view = dict(width=640, height=480, camera="overview") | kw
    with pytest.raises(RenderError, match=pattern):
        check_view(plant.mj, **view)


def test_a_good_view_passes(plant):
    check_view(plant.mj, width=320, height=240, camera="side")


def test_the_scripts_camera_choices_are_the_scenes_cameras(plant):
    from mjdetumble.sim.mjcf import CAMERAS

    assert tuple(plant.mj.camera(i).name for i in range(plant.mj.ncam)) == CAMERAS
