"""The shortest bounded-curvature paths (OMPL) against an independent package and closed-form cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("ompl")

from cfr_gym.paths.bounded_curvature import (
    SETTLING_ALLOWANCE_S,
    TIME_FACTOR,
    fair_time_limit,
    parking_bound,
    sample_path,
    shortest_length,
)

RADIUS = 1.0 / 2.91


def random_poses(n: int, seed: int) -> list[tuple[tuple[float, float, float], tuple[float, float, float]]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        d, b, h = rng.uniform(0.2, 3.0), rng.uniform(-math.pi, math.pi), rng.uniform(-math.pi, math.pi)
        out.append(((d * math.cos(b), d * math.sin(b), h), (0.0, 0.0, 0.0)))
    return out


def test_reeds_shepp_length_agrees_with_rsplan_and_is_never_longer() -> None:
    """rsplan (an independent Reeds-Shepp implementation) finds the same length on most poses.

    Where they differ, OMPL's path is the shorter one (rsplan searches fewer words: on the pose
    below it returns a forward LSR of 2.054 m where OMPL has a 1.943 m path with one cusp), and
    the feasibility of OMPL's path is checked by the sampling test.
    """
    rsplan = pytest.importorskip("rsplan")
    same = 0
    poses = random_poses(200, 1)
    for start, goal in poses:
        ours = shortest_length(start, goal, RADIUS, "reversing")
        theirs = rsplan.path(start, goal, RADIUS, 0.0, 0.01).total_length
        assert ours <= theirs + 1e-9, (start, ours, theirs)
        same += abs(ours - theirs) <= 1e-6 * max(1.0, theirs)
    assert same >= 0.5 * len(poses)
    start = (-1.5546346346478421, 0.5001285398999056, -2.2358110930610913)
    assert rsplan.path(start, (0, 0, 0), RADIUS, 0.0, 0.01).total_length == pytest.approx(2.0538, abs=1e-3)
    assert shortest_length(start, (0, 0, 0), RADIUS, "reversing") == pytest.approx(1.9429, abs=1e-3)
    assert sample_path(start, (0, 0, 0), RADIUS, "reversing").cusps == 1


def test_dubins_closed_form_cases() -> None:
    r = RADIUS
    assert shortest_length((0, 0, 0), (2.0, 0, 0), r, "forward") == pytest.approx(2.0)
    assert shortest_length((0, 0, 0), (r, r, math.pi / 2), r, "forward") == pytest.approx(math.pi * r / 2)
    assert shortest_length((0, 0, 0), (0, 2 * r, math.pi), r, "forward") == pytest.approx(math.pi * r)
    # straight behind: a U-turn, a straight, a U-turn is not shorter than the two-circle LSL word 2 pi r + d
    assert shortest_length((0, 0, 0), (-3.0, 0, 0), r, "forward") == pytest.approx(2 * math.pi * r + 3.0)
    # in reverse it is just 3 m backwards
    assert shortest_length((0, 0, 0), (-3.0, 0, 0), r, "reversing") == pytest.approx(3.0)


def test_dubins_is_never_shorter_than_reeds_shepp_nor_than_the_straight_line() -> None:
    for start, goal in random_poses(200, 2):
        dubins = shortest_length(start, goal, RADIUS, "forward")
        reeds = shortest_length(start, goal, RADIUS, "reversing")
        straight = math.hypot(start[0] - goal[0], start[1] - goal[1])
        assert dubins >= reeds - 1e-9
        assert reeds >= straight - 1e-9


@pytest.mark.parametrize("motion_class", ["forward", "reversing"])
def test_sampled_path_is_feasible_and_as_long_as_the_bound(motion_class: str) -> None:
    for start, goal in random_poses(20, 3):
        path = sample_path(start, goal, RADIUS, motion_class, spacing=0.005)
        assert np.allclose(path.poses[0], start, atol=1e-9)
        end = path.poses[-1]
        assert math.hypot(end[0] - goal[0], end[1] - goal[1]) < 1e-6
        assert abs(math.remainder(end[2] - goal[2], 2 * math.pi)) < 1e-6
        # the chord across a cusp cuts its corner by at most one sample spacing
        bound = shortest_length(start, goal, RADIUS, motion_class)
        assert bound - 0.005 * (path.cusps + 1) <= path.arc[-1] <= bound + 1e-6
        turn = np.abs(np.remainder(np.diff(path.poses[:, 2]) + math.pi, 2 * math.pi) - math.pi)
        step = np.diff(path.arc)
        # away from cusps (where a chord spans a turn-back) the heading turns at most 1/r per metre
        d = path.direction
        change = d[:-1] != d[1:]
        near_cusp = change.copy()
        near_cusp[1:] |= change[:-1]
        near_cusp[:-1] |= change[1:]
        moving = (step > 1e-6) & ~near_cusp
        assert np.all(turn[moving] <= step[moving] / RADIUS * (1 + 1e-3) + 1e-9)  # |c| <= 1/r
        if motion_class == "forward":
            assert path.cusps == 0 and np.all(path.direction > 0)


def test_bound_time_and_fair_limit() -> None:
    bound = parking_bound((-3.0, 0.0, 0.0), (0, 0, 0), u_max=0.3, c_max=2.91, motion_class="forward")
    assert bound.length == pytest.approx(3.0)
    assert bound.time == pytest.approx(10.0)
    assert bound.time_limit == pytest.approx(TIME_FACTOR * 10.0 + SETTLING_ALLOWANCE_S)
    assert fair_time_limit(0.0) == SETTLING_ALLOWANCE_S


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: shortest_length((0, 0), (0, 0, 0), RADIUS, "forward"), "start"),
        (lambda: shortest_length((0, 0, 0), (0, math.nan, 0), RADIUS, "forward"), "goal"),
        (lambda: shortest_length((0, 0, 0), (1, 0, 0), 0.0, "forward"), "radius"),
        (lambda: shortest_length((0, 0, 0), (1, 0, 0), RADIUS, "sideways"), "motion_class"),
        (lambda: parking_bound((0, 0, 0), (1, 0, 0), -0.3, 2.91, "forward"), "u_max"),
        (lambda: fair_time_limit(math.inf), "minimum_time"),
    ],
)
def test_bad_inputs_name_themselves(call, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        call()
