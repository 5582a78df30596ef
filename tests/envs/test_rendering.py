"""Drawing the robot from its state: the off-screen image, the human window and the view that follows.

Everything runs headless: SDL's dummy video driver stands in for a display.
"""

import importlib
import importlib.util
import math
import os
import sys
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # before pygame is imported anywhere
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import numpy as np
import pytest
from gymnasium.error import DependencyNotInstalled

from cfr_gym.model.kinematics import chord_length
from cfr_gym.model.parameters import FrameParams

pytest.importorskip("pygame")


def _load_rendering():
    """``cfr_gym.envs.rendering``; loaded from its file while the package has no ``__init__`` yet."""
    try:
        return importlib.import_module("cfr_gym.envs.rendering")
    except ModuleNotFoundError:
        path = Path(__file__).resolve().parents[2] / "cfr_gym" / "envs" / "rendering.py"
        spec = importlib.util.spec_from_file_location("cfr_gym_envs_rendering", path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module  # dataclasses look their module up here
        spec.loader.exec_module(module)
        return module


rendering = _load_rendering()
Renderer = rendering.Renderer
RenderScene = rendering.RenderScene
follow_view = rendering.follow_view
robot_geometry = rendering.robot_geometry
world_to_pixel = rendering.world_to_pixel

FRAME = FrameParams()
WHITE = (255, 255, 255)
POSE = (1.0, 0.5, 0.3)


@pytest.fixture(scope="module")
def renderer():
    """One off-screen renderer shared by the image tests (600 x 600, the default)."""
    r = Renderer("rgb_array")
    yield r
    r.close()


def scene(**changes):
    """The robot, straight, at ``POSE`` in the default view; ``changes`` override fields."""
    fields = {"pose": POSE, "deflection": (0.0, 0.0), "frame": FRAME}
    fields.update(changes)
    return RenderScene(**fields)


def pixel_of(xy, s, image):
    """Integer ``(row, column)`` of world point ``xy`` [m] in ``image`` drawn from scene ``s``."""
    height, width = image.shape[:2]
    col, row = world_to_pixel(xy, s.view_center, s.view_half_width, width, height)
    return int(row), int(col)


def has_dark_pixel_near(image, row_col, radius=3, level=120):
    """Whether any pixel within ``radius`` of ``row_col`` has every channel below ``level``."""
    row, col = row_col
    patch = image[max(row - radius, 0) : row + radius + 1, max(col - radius, 0) : col + radius + 1]
    return bool(np.any(np.all(patch < level, axis=-1)))


def axle_midpoints(pose, deflection=(0.0, 0.0)):
    """World ``(P_r, P_f)`` [m] from the chord formula, independently of the renderer."""
    x, y, phi = pose
    half_d = 0.5 * float(chord_length(*deflection, FRAME.length))
    t = np.array([math.cos(phi), math.sin(phi)])
    return np.array([x, y]) - half_d * t, np.array([x, y]) + half_d * t


# --------------------------------------------------------------------- the rgb_array image


def test_rgb_array_is_height_by_width_by_3_uint8_for_default_and_custom_sizes(renderer):
    image = renderer.render(scene())
    assert image.shape == (600, 600, 3) and image.dtype == np.uint8
    wide = Renderer("rgb_array", width=320, height=200)
    image = wide.render(scene())
    assert image.shape == (200, 320, 3) and image.dtype == np.uint8
    wide.close()


def test_world_to_pixel_puts_the_view_centre_mid_image_and_flips_y():
    # 600 px across 2 x 3.0 m: 100 px/m; the centre (1, 1) m maps to pixel (300, 200) of a 600 x 400 image.
    np.testing.assert_allclose(world_to_pixel((1.0, 1.0), (1.0, 1.0), 3.0, 600, 400), (300.0, 200.0))
    np.testing.assert_allclose(world_to_pixel((4.0, 1.0), (1.0, 1.0), 3.0, 600, 400), (600.0, 200.0))
    np.testing.assert_allclose(world_to_pixel((1.0, 2.0), (1.0, 1.0), 3.0, 600, 400), (300.0, 100.0))  # up = fewer rows


def test_robot_is_drawn_at_its_pose_and_far_corner_stays_white(renderer):
    s = scene()
    image = renderer.render(s)
    rear, front = axle_midpoints(POSE)
    assert has_dark_pixel_near(image, pixel_of(rear, s, image))
    assert has_dark_pixel_near(image, pixel_of(front, s, image))
    # (3.25, -3.25) lies between grid lines (every 0.5 m), far from the robot.
    assert tuple(image[pixel_of((3.25, -3.25), s, image)]) == WHITE


def test_moving_the_robot_moves_the_drawing(renderer):
    s = scene()
    image_here = renderer.render(s)
    image_moved = renderer.render(scene(pose=(-1.5, -1.0, 2.0)))
    _, front_here = axle_midpoints(POSE)
    _, front_moved = axle_midpoints((-1.5, -1.0, 2.0))
    assert has_dark_pixel_near(image_here, pixel_of(front_here, s, image_here))
    assert not has_dark_pixel_near(image_moved, pixel_of(front_here, s, image_moved))
    assert has_dark_pixel_near(image_moved, pixel_of(front_moved, s, image_moved))


def test_bent_frame_is_drawn_differently_from_a_straight_one(renderer):
    straight = renderer.render(scene())
    bent = renderer.render(scene(deflection=(0.4, -0.4)))
    assert not np.array_equal(straight, bent)


def test_strip_runs_from_rear_to_front_axle_with_the_axle_slopes():
    delta_f, delta_r = 0.4, -0.2
    geom = robot_geometry(POSE, (delta_f, delta_r), FRAME)
    rear, front = axle_midpoints(POSE, (delta_f, delta_r))
    np.testing.assert_allclose(geom.strip[0], rear, atol=1e-12)
    np.testing.assert_allclose(geom.strip[-1], front, atol=1e-12)
    phi = POSE[2]
    start, end = geom.strip[1] - geom.strip[0], geom.strip[-1] - geom.strip[-2]
    # Chord-relative slope of the first / last strip segment approaches delta_r / delta_f.
    assert math.atan2(start[1], start[0]) - phi == pytest.approx(delta_r, abs=0.05)
    assert math.atan2(end[1], end[0]) - phi == pytest.approx(delta_f, abs=0.05)
    # Each axle is perpendicular to its own heading and 2a long; the left wheel is on the left.
    front_axle = geom.axles[0][0] - geom.axles[0][1]
    assert np.linalg.norm(front_axle) == pytest.approx(2 * FRAME.half_track)
    assert float(np.dot(front_axle, [math.cos(phi + delta_f), math.sin(phi + delta_f)])) == pytest.approx(0, abs=1e-12)
    heading = (math.cos(phi + delta_f), math.sin(phi + delta_f))
    assert heading[0] * front_axle[1] - heading[1] * front_axle[0] > 0  # left of the axle heading


@pytest.mark.parametrize(
    "extra",
    [
        {"path_xy": np.column_stack([np.linspace(-3, 3, 50), np.sin(np.linspace(-3, 3, 50))])},
        {"goal_pose": (-2.0, 2.0, 0.5), "goal_radius": 0.3},
        {"trail_xy": np.column_stack([np.linspace(-2, 1, 40), np.linspace(-2, 0.5, 40)])},
        {"odometry_pose": (1.3, 0.9, 0.6)},
        {"reference_xy": (-1.0, -2.0)},
    ],
    ids=["path", "goal", "trail", "odometry", "reference"],
)
def test_each_overlay_changes_the_image(renderer, extra):
    assert not np.array_equal(renderer.render(scene()), renderer.render(scene(**extra)))


def test_text_is_drawn_top_left_when_fonts_are_available(renderer):
    plain = renderer.render(scene())
    with_text = renderer.render(scene(text=("t = 3.2 s", "e = 0.41 m")))
    if renderer._get_font() is None:
        pytest.skip("this pygame has no font support; text is skipped by design")
    changed = np.argwhere(np.any(plain != with_text, axis=-1))
    assert len(changed) > 0
    assert changed[:, 0].max() < 100 and changed[:, 1].max() < 200  # top-left corner only


def test_far_off_or_diverged_geometry_does_not_break_drawing(renderer):
    # A path kilometres away, a huge success circle and a NaN pose must neither raise nor wrap into view.
    s = scene(
        pose=(math.nan, 0.0, 0.0),
        path_xy=np.array([[-1e9, 5e8], [1e9, 5e8]]),
        goal_pose=(1e7, 1e7, 0.0),
        goal_radius=1e6,
        odometry_pose=(math.inf, 0.0, 0.0),
    )
    image = renderer.render(s)
    assert np.all(image == renderer.render(RenderScene(pose=(99.0, 99.0, 0.0), deflection=(0, 0), frame=FRAME)))


# --------------------------------------------------------------------- construction errors


def test_unknown_render_mode_is_rejected_naming_the_allowed_modes():
    with pytest.raises(ValueError, match=r"rgb_array.*human"):
        Renderer("ansi")


def test_missing_pygame_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "pygame", None)  # makes `import pygame` raise ImportError
    with pytest.raises(DependencyNotInstalled, match=r"pip install \"cfr-gym\[render\]\""):
        Renderer("rgb_array")


def test_malformed_scene_fields_are_rejected_by_name():
    with pytest.raises(ValueError, match="path_xy"):
        scene(path_xy=np.zeros((5, 3)))
    with pytest.raises(ValueError, match="view_half_width"):
        scene(view_half_width=0.0)


# --------------------------------------------------------------------- the view that follows the robot


def test_follow_view_keeps_the_centre_while_the_robot_is_near_the_middle():
    assert follow_view((0.5, -0.5), (0.0, 0.0), 3.5) == (0.0, 0.0)
    assert follow_view((2.0, 2.0), (0.0, 0.0), 3.5) == (0.0, 0.0)  # 2.0 < 0.6 * 3.5 = 2.1


def test_follow_view_recentres_on_the_robot_near_the_edge():
    assert follow_view((3.2, 0.0), (0.0, 0.0), 3.5) == (3.2, 0.0)
    assert follow_view((10.0, -2.3, 1.0), (10.0, 0.0), 3.5) == (10.0, -2.3)  # a pose (x, y, phi) works too
    # A short image (half height 1.0 m) recentres on vertical drift sooner than a square one.
    assert follow_view((0.0, 0.8), (0.0, 0.0), 3.5, half_height=1.0) == (0.0, 0.8)


# --------------------------------------------------------------------- the human window


def test_human_mode_renders_to_a_window_and_closes_twice():
    human = Renderer("human", width=200, height=150, render_fps=1000)
    assert human.render(scene(text=("human",))) is None
    human.close()
    human.close()
