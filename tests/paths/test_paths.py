"""Behaviour of ``cfr_gym.paths``: the dense arc-length table, its queries and its constructors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import quad

from cfr_gym.paths import (
    MAX_SPACING,
    Path,
    circle,
    line,
    make_path,
    random_path,
    shapes,
    sine,
    waypoints,
    wrap_angle,
)

# A figure eight (Lissajous curve x = sin t, y = sin 2t / 2, scaled): it crosses itself at the
# origin, once at s = 0 (= length) and once half-way round, at right angles.
_EIGHT_T = np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False)
EIGHT_POINTS = np.column_stack((2.0 * np.sin(_EIGHT_T), np.sin(2.0 * _EIGHT_T)))


@pytest.fixture(scope="module")
def eight() -> Path:
    return waypoints(EIGHT_POINTS, closed=True)


def all_shapes() -> list[Path]:
    return [
        line(),
        circle(),
        circle(radius=0.5, start=(1.0, -2.0), heading=2.0, turns=0.25),
        sine(),
        sine(amplitude=0.4, wavelength=2.0, length_x=3.0, start=(1.0, 1.0), heading=-0.7),
        waypoints([[0.0, 0.0], [1.0, 0.5], [2.0, 0.0], [3.0, 0.4]]),
        waypoints(EIGHT_POINTS, closed=True),
        random_path(np.random.default_rng(3)),
    ]


# --- the table -----------------------------------------------------------------------------------


@pytest.mark.parametrize("path", all_shapes(), ids=lambda p: p.name)
def test_every_table_starts_at_zero_with_spacing_at_most_5_mm(path: Path) -> None:
    steps = np.diff(path.s)
    assert path.s[0] == 0.0
    assert path.s[-1] == path.length
    assert np.all(steps > 0.0)
    assert steps.max() <= MAX_SPACING
    table = path.table()
    assert table.shape == (path.s.size, 5)
    assert table.dtype == np.float64 and table.flags.c_contiguous
    np.testing.assert_array_equal(table[:, 3], path.heading)


@pytest.mark.parametrize("path", all_shapes(), ids=lambda p: p.name)
def test_heading_is_unwrapped_and_its_slope_is_the_curvature(path: Path) -> None:
    # Continuous heading (no 2 pi jumps) whose derivative along s is the tabulated curvature.
    slope = np.diff(path.heading) / np.diff(path.s)
    mid_curvature = 0.5 * (path.curvature[1:] + path.curvature[:-1])
    np.testing.assert_allclose(slope, mid_curvature, atol=1e-3)


@pytest.mark.parametrize("path", all_shapes(), ids=lambda p: p.name)
def test_position_follows_the_heading(path: Path) -> None:
    # Each table step is as long as its arc-length step, and goes in the direction of the mean
    # heading to O(ds^2 dk/ds) ~ 1e-5 rad; an integration off by one sample would be off by k ds ~ 5e-3 rad.
    step = np.hypot(np.diff(path.x), np.diff(path.y))
    direction = np.arctan2(np.diff(path.y), np.diff(path.x))
    mid_heading = 0.5 * (path.heading[1:] + path.heading[:-1])
    np.testing.assert_allclose(step, np.diff(path.s), rtol=1e-4)  # chord = arc (1 - k^2 ds^2 / 24)
    np.testing.assert_allclose(wrap_angle(direction - mid_heading), 0.0, atol=1e-4)


def test_arrays_are_read_only() -> None:
    path = line()
    with pytest.raises(ValueError, match="read-only"):
        path.x[0] = 1.0


# --- line ----------------------------------------------------------------------------------------


def test_line_has_the_requested_length_and_positions() -> None:
    path = line(length=3.0, start=(1.0, 2.0), heading=math.pi / 2)
    assert path.length == pytest.approx(3.0, abs=1e-12)
    assert path.name == "line" and not path.closed
    np.testing.assert_allclose(path.position(1.25), [1.0, 3.25], atol=1e-12)
    np.testing.assert_allclose(path.pose_at([0.0, 3.0]), [[1.0, 2.0, math.pi / 2], [1.0, 5.0, math.pi / 2]], atol=1e-12)
    assert path.curvature_at(2.0) == 0.0
    assert path.max_abs_curvature == 0.0


# --- circle --------------------------------------------------------------------------------------


def test_circle_is_anticlockwise_round_the_centre_left_of_the_start() -> None:
    radius = 1.5
    path = circle(radius=radius)
    distance = np.hypot(path.x - 0.0, path.y - radius)
    np.testing.assert_allclose(distance, radius, atol=1e-9)
    np.testing.assert_allclose(path.curvature, 1.0 / radius)
    assert path.closed
    assert path.length == pytest.approx(2.0 * math.pi * radius, abs=1e-12)
    s = np.array([0.0, 0.3, 1.234567, 5.0, path.length])
    np.testing.assert_allclose(path.heading_at(s), s / radius, atol=1e-12)
    # A quarter turn later the robot is level with the centre, on its right, heading north.
    np.testing.assert_allclose(path.position(path.length / 4), [radius, radius], atol=1e-5)


def test_partial_circle_is_not_closed() -> None:
    arc = circle(radius=2.0, turns=0.5)
    assert not arc.closed
    assert arc.length == pytest.approx(2.0 * math.pi)
    np.testing.assert_allclose(arc.position(arc.length), [0.0, 4.0], atol=1e-12)


# --- sine ----------------------------------------------------------------------------------------

A, WAVELENGTH, LENGTH_X = 0.25, 3.0, 6.0
K = 2.0 * math.pi / WAVELENGTH


def _sine_arc_length(x: float) -> float:
    return quad(lambda u: math.sqrt(1.0 + (A * K * math.cos(K * u)) ** 2), 0.0, x, limit=200)[0]


def _sine_curvature(x: float) -> float:
    dy, ddy = A * K * math.cos(K * x), -A * K * K * math.sin(K * x)
    return ddy / (1.0 + dy * dy) ** 1.5


@pytest.fixture(scope="module")
def wave() -> Path:
    return sine(amplitude=A, wavelength=WAVELENGTH, length_x=LENGTH_X)


def test_sine_arc_length_matches_quadrature(wave: Path) -> None:
    assert wave.length == pytest.approx(_sine_arc_length(LENGTH_X), abs=1e-6)
    for i in (137, 600, 1001):  # the table's own arc lengths, not just the total
        assert wave.s[i] == pytest.approx(_sine_arc_length(wave.x[i]), abs=1e-6)


def test_sine_samples_lie_on_the_curve_with_analytic_curvature(wave: Path) -> None:
    np.testing.assert_allclose(wave.y, A * np.sin(K * wave.x), atol=1e-12)
    for i in (0, 250, 777, wave.s.size - 1):
        assert wave.curvature[i] == pytest.approx(_sine_curvature(wave.x[i]), abs=1e-9)
    # Between samples the interpolated curvature still matches the formula closely.
    for x in (0.4, 1.9, 4.2):
        assert wave.curvature_at(_sine_arc_length(x)) == pytest.approx(_sine_curvature(x), abs=1e-4)


def test_sine_peaks_in_curvature_at_its_crests(wave: Path) -> None:
    peak = A * K**2
    assert wave.max_abs_curvature == pytest.approx(peak, rel=1e-5)
    crest = _sine_arc_length(WAVELENGTH / 4)  # top crest: turning right
    assert wave.curvature_at(crest) == pytest.approx(-peak, abs=1e-4)  # linear interpolation between samples
    assert wave.heading_at(crest) == pytest.approx(0.0, abs=1e-6)


def test_sine_is_placed_by_start_and_heading() -> None:
    turned = sine(start=(1.0, 2.0), heading=math.pi / 2)
    np.testing.assert_allclose(turned.position(0.0), [1.0, 2.0])
    np.testing.assert_allclose(turned.position(turned.length), [1.0, 2.0 + LENGTH_X], atol=1e-9)
    assert turned.heading[0] == pytest.approx(math.pi / 2 + math.atan(A * K))


# --- waypoints -----------------------------------------------------------------------------------


def test_waypoints_pass_through_their_points_and_are_c1() -> None:
    points = np.array([[0.0, 0.0], [1.0, 0.5], [1.5, 1.5], [3.0, 1.0], [3.2, -0.5]])
    path = waypoints(points)
    for point in points:
        s = path.nearest(point)
        np.testing.assert_allclose(path.position(s), point, atol=1e-6)
    # C1: the heading never jumps, not even at the waypoints (steps bounded by k * ds).
    steps = np.abs(np.diff(path.heading))
    assert steps.max() <= path.max_abs_curvature * path.spacing * 1.01


def test_two_waypoints_make_a_straight_line() -> None:
    path = waypoints([[0.0, 0.0], [3.0, 4.0]])
    assert path.length == pytest.approx(5.0)
    np.testing.assert_allclose(path.curvature, 0.0, atol=1e-12)
    np.testing.assert_allclose(path.heading, math.atan2(4.0, 3.0))


def test_closed_waypoint_loop_joins_smoothly(eight: Path) -> None:
    assert eight.closed
    np.testing.assert_allclose(eight.position(eight.length), eight.position(0.0), atol=1e-9)
    assert wrap_angle(eight.heading[-1] - eight.heading[0]) == pytest.approx(0.0, abs=1e-9)
    assert eight.curvature[-1] == pytest.approx(eight.curvature[0], abs=1e-6)
    # A figure eight turns left and right equally: net rotation zero.
    assert eight.heading[-1] - eight.heading[0] == pytest.approx(0.0, abs=1e-9)


def test_waypoints_within_c_max_are_accepted() -> None:
    path = waypoints([[0.0, 0.0], [1.0, 0.2], [2.0, 0.0]], c_max=2.9)
    assert path.max_abs_curvature <= 2.9


@pytest.mark.parametrize(
    ("points", "kwargs", "message"),
    [
        ([], {}, r"at least 2 points, got 0"),
        ([[1.0, 2.0]], {}, r"waypoints path needs at least 2 points, got 1"),
        ([[0.0, 0.0], [1.0, 1.0]], {"closed": True}, r"closed waypoints path needs at least 3 points"),
        ([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]], {}, r"shape \(n, 2\), got shape \(2, 3\)"),
        ([[0.0, 0.0], [1.0], [2.0, 0.0]], {}, r"\(n, 2\) array"),
        ([[0.0, 0.0], [1.0, math.nan], [2.0, 0.0]], {}, r"finite: point 1"),
        ([[0.0, 0.0], [1.0, math.inf]], {}, r"finite: point 1"),
        ([[0.0, 0.0], [1.0, 1.0], [1.0, 1.0], [2.0, 0.0]], {}, r"points 1 and 2 are the same point"),
        ([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 0.0]], {"closed": True}, r"repeats the first"),
        (
            [[0.0, 0.0], [0.3, 0.3], [0.0, 0.6]],
            {"c_max": 2.9},
            r"waypoints path is too tight: max \|curvature\| [\d.]+ 1/m at s = [\d.]+ m exceeds c_max = 2.9 1/m",
        ),
    ],
    ids=["empty", "one", "closed-two", "shape", "ragged", "nan", "inf", "duplicate", "closed-repeat", "tight"],
)
def test_bad_waypoints_are_rejected_with_a_message_naming_the_problem(points, kwargs, message) -> None:
    with pytest.raises(ValueError, match=message):
        waypoints(points, **kwargs)


# --- queries -------------------------------------------------------------------------------------


def test_queries_are_vectorised_over_arc_length(wave: Path) -> None:
    s = np.linspace(0.0, wave.length, 12).reshape(3, 4)
    assert wave.position(s).shape == (3, 4, 2)
    assert wave.pose_at(s).shape == (3, 4, 3)
    assert np.shape(wave.heading_at(s)) == (3, 4)
    assert np.shape(wave.curvature_at(s)) == (3, 4)
    assert isinstance(wave.heading_at(1.0), float)
    np.testing.assert_allclose(wave.pose_at(s)[..., :2], wave.position(s))


@pytest.mark.parametrize("bad", [-0.01, 5.01, [0.0, 6.0], math.inf])
def test_arc_length_outside_the_path_is_rejected(bad) -> None:
    path = line(length=5.0)
    with pytest.raises(ValueError, match=r"arc length s = .* outside the path's range \[0, 5\] m"):
        path.position(bad)


def test_closed_paths_reject_arc_length_past_the_end_too() -> None:
    loop = circle()
    with pytest.raises(ValueError, match="closed path"):
        loop.heading_at(loop.length + 0.1)


def test_nan_arc_length_is_rejected() -> None:
    with pytest.raises(ValueError, match="NaN"):
        line().curvature_at([1.0, math.nan])


# --- nearest -------------------------------------------------------------------------------------


@pytest.mark.parametrize("distance_from_centre", [0.4, 1.0, 1.7], ids=["inside", "on", "outside"])
def test_nearest_on_a_circle_is_the_radial_projection(distance_from_centre: float) -> None:
    loop = circle(radius=1.0)
    for angle in (0.3, 1.234567, 2.5, 4.0):  # angle travelled from the start, anticlockwise
        point = (distance_from_centre * math.sin(angle), 1.0 - distance_from_centre * math.cos(angle))
        assert loop.nearest(point) == pytest.approx(angle, abs=1e-6)
        assert loop.nearest(point, s_hint=angle - 0.2) == pytest.approx(angle, abs=1e-6)


def test_nearest_with_a_hint_stays_on_its_branch_of_a_figure_eight(eight: Path) -> None:
    half = eight.nearest((0.0, 0.0), s_hint=eight.length / 2)
    assert half == pytest.approx(eight.length / 2, abs=0.05)  # the crossing, second time round
    point = eight.position(0.03)  # on the first branch, 3 cm past the crossing
    # A global search finds the branch the point is on ...
    assert eight.nearest(point) == pytest.approx(0.03, abs=1e-6)
    # ... but a robot known to be on the other branch stays on it.
    hinted = eight.nearest(point, s_hint=half, window=0.5)
    assert abs(hinted - half) < 0.1
    np.testing.assert_allclose(eight.position(hinted), [0.0, 0.0], atol=0.05)


def test_nearest_is_continuous_not_quantised_to_the_table(wave: Path) -> None:
    s_true = np.linspace(1.0, 1.02, 201)  # 0.1 mm steps, 50 per table spacing
    x, y, _ = wave.pose_from_errors(s_true, 0.08, 0.0)
    found = np.array([wave.nearest((xi, yi), s_hint=1.0) for xi, yi in zip(x, y, strict=True)])
    np.testing.assert_allclose(found, s_true, atol=1e-8)
    assert np.all(np.diff(found) > 0.0)


def test_nearest_clamps_to_the_ends() -> None:
    path = line(length=2.0)
    assert path.nearest((-1.0, 0.3)) == 0.0
    assert path.nearest((5.0, -0.3), s_hint=1.9) == 2.0


def test_nearest_rejects_a_bad_point() -> None:
    with pytest.raises(ValueError, match="point"):
        line().nearest((math.nan, 0.0))
    with pytest.raises(ValueError, match="point"):
        line().nearest((1.0, 2.0, 3.0))


# --- Frenet errors -------------------------------------------------------------------------------


def test_frenet_signs_left_is_positive() -> None:
    path = line(heading=0.0)
    lateral, heading_error, longitudinal = path.frenet_errors(1.0, 0.1, 0.2, 1.0)
    assert lateral == pytest.approx(0.1)
    assert heading_error == pytest.approx(0.2)
    assert longitudinal == pytest.approx(0.0)
    assert path.frenet_errors(1.0, -0.1, 0.0, 1.0).lateral == pytest.approx(-0.1)


def test_heading_error_is_wrapped_to_minus_pi_pi() -> None:
    path = circle()  # unwrapped heading reaches 2 pi at the end
    assert path.frenet_errors(0.0, 0.0, 0.0, path.length).heading_error == pytest.approx(0.0, abs=1e-12)
    assert path.frenet_errors(0.0, 0.0, math.pi, 0.0).heading_error == pytest.approx(math.pi)
    assert path.frenet_errors(0.0, 0.0, -math.pi, 0.0).heading_error == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == math.pi


def test_frenet_errors_and_pose_from_errors_are_inverse(wave: Path) -> None:
    rng = np.random.default_rng(7)
    s = rng.uniform(0.0, wave.length, 50)
    lateral = rng.uniform(-0.3, 0.3, 50)
    heading_error = rng.uniform(-3.0, 3.0, 50)
    x, y, phi = wave.pose_from_errors(s, lateral, heading_error)
    errors = wave.frenet_errors(x, y, phi, s)
    np.testing.assert_allclose(errors.lateral, lateral, atol=1e-12)
    np.testing.assert_allclose(errors.heading_error, heading_error, atol=1e-12)
    np.testing.assert_allclose(errors.longitudinal, 0.0, atol=1e-12)
    # And the pose's orthogonal projection is the path point it was built from.
    for i in range(0, 50, 7):
        assert wave.nearest((x[i], y[i]), s_hint=s[i]) == pytest.approx(s[i], abs=1e-8)


# --- random paths --------------------------------------------------------------------------------


def test_random_path_is_deterministic_for_a_seed() -> None:
    first = random_path(np.random.default_rng(42))
    second = random_path(np.random.default_rng(42))
    np.testing.assert_array_equal(first.table(), second.table())
    other = random_path(np.random.default_rng(43))
    assert not np.allclose(first.curvature, other.curvature)


@pytest.mark.parametrize("seed", range(6))
def test_random_path_respects_length_start_and_curvature_bound(seed: int) -> None:
    c_max, fraction = 2.9, 0.6
    path = random_path(np.random.default_rng(seed), length=4.0, c_max=c_max, curvature_fraction=fraction)
    assert path.name == "random"
    assert path.length == pytest.approx(4.0, abs=1e-12)
    np.testing.assert_array_equal(path.pose_at(0.0), [0.0, 0.0, 0.0])
    bound = fraction * c_max
    assert 0.3 * bound - 1e-12 <= path.max_abs_curvature <= bound + 1e-12


def _plain_random_path(rng: np.random.Generator, length: float = 6.0) -> dict[str, np.ndarray]:
    """The random path's definition written out with (n, 3) arrays and np.sum, as first implemented."""
    c_max, fraction = shapes.DEFAULT_C_MAX, 0.6
    amplitudes, wavelengths = rng.uniform(-1.0, 1.0, 3), rng.uniform(1.0, 4.0, 3)
    phases, scale = rng.uniform(0.0, 2.0 * math.pi, 3), float(rng.uniform(0.3, 1.0))
    omega = 2.0 * math.pi / wavelengths
    dense = np.linspace(0.0, length, 20 * shapes.table_segments(length) + 1)
    peak = float(np.max(np.abs(np.sum(amplitudes * np.sin(np.outer(dense, omega) + phases), axis=1))))
    amplitudes = amplitudes * (scale * fraction * c_max / peak)
    heading = np.sum(amplitudes / omega * (np.cos(phases) - np.cos(np.outer(dense, omega) + phases)), axis=1)
    step = np.diff(dense)
    x = np.concatenate(([0.0], np.cumsum(0.5 * (np.cos(heading[1:]) + np.cos(heading[:-1])) * step)))
    y = np.concatenate(([0.0], np.cumsum(0.5 * (np.sin(heading[1:]) + np.sin(heading[:-1])) * step)))
    table = dense[::20]
    curvature = np.sum(amplitudes * np.sin(np.outer(table, omega) + phases), axis=1)
    return {"s": table, "x": x[::20], "y": y[::20], "heading": heading[::20], "curvature": curvature}


@pytest.mark.parametrize(("seed", "length"), [(0, 6.0), (20, 6.0), (1, 0.004), (2, 2.0), (3, 9.7), (4, 6.0)])
def test_random_paths_are_bit_for_bit_the_plain_definition(seed: int, length: float) -> None:
    # the fast evaluation (1-D columns, the peak searched where it can be) keeps every seed's path;
    # bytes, not values, are compared, so that a -0.0 for 0.0 (seed 20's first heading) counts
    path = random_path(np.random.default_rng(seed), length=length)
    plain = _plain_random_path(np.random.default_rng(seed), length)
    for column, expected in plain.items():
        assert getattr(path, column).tobytes() == expected.tobytes(), column


def test_the_peak_search_finds_the_full_grid_maximum_between_table_samples() -> None:
    rng = np.random.default_rng(11)
    between = 0
    for _ in range(300):
        amplitudes, wavelengths = rng.uniform(-1.0, 1.0, 3), rng.uniform(1.0, 4.0, 3)
        phases = rng.uniform(0.0, 2.0 * math.pi, 3)
        dense = shapes._dense_grid(float(rng.choice([0.004, 0.5, 6.0, 12.0])))
        values = np.abs(shapes._curvature_profile(dense, amplitudes, wavelengths, phases))
        assert shapes._peak_curvature(dense, amplitudes, wavelengths, phases) == np.max(values)
        between += int(np.argmax(values)) % 20 != 0
    assert between > 100  # many maxima lie between table samples (most others at an end): the search is exercised


def test_random_path_needs_a_generator() -> None:
    with pytest.raises(TypeError, match="Generator"):
        random_path(42)  # type: ignore[arg-type]


# --- make_path -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("spec", "name", "length"),
    [
        ("line", "line", 5.0),
        ("circle", "circle", 2.0 * math.pi),
        ("sine", "sine", None),
        ({"type": "line", "length": 3.0}, "line", 3.0),
        ({"type": "circle", "radius": 1.5}, "circle", 3.0 * math.pi),
        ({"type": "sine", "amplitude": 0.3}, "sine", None),
        ({"type": "waypoints", "points": [[0, 0], [3, 4]], "closed": False}, "waypoints", 5.0),
        ({"type": "line", "length": 1.0, "name": "short"}, "short", 1.0),
    ],
)
def test_make_path_parses_names_and_dicts(spec, name: str, length: float | None) -> None:
    path = make_path(spec)
    assert path.name == name
    if length is not None:
        assert path.length == pytest.approx(length)


def test_make_path_returns_an_existing_path_as_is() -> None:
    path = circle()
    assert make_path(path) is path


def test_make_path_random_draws_from_rng() -> None:
    path = make_path("random", rng=np.random.default_rng(5), c_max=2.0)
    assert path.name == "random"
    assert path.max_abs_curvature <= 0.6 * 2.0 + 1e-12
    with pytest.raises(ValueError, match="needs rng"):
        make_path("random")


@pytest.mark.parametrize("path", all_shapes(), ids=lambda p: p.name)
def test_to_dict_is_json_and_make_path_rebuilds_it(path: Path) -> None:
    description = json.loads(json.dumps(path.to_dict()))
    assert description["type"] == path.name
    assert description["length"] == path.length
    rebuilt = make_path(description)
    np.testing.assert_allclose(rebuilt.table(), path.table(), atol=1e-12)
    assert rebuilt.closed == path.closed


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("spiral", r"unknown path type 'spiral'; allowed types: circle, line, random, sine, waypoints"),
        ({"radius": 1.0}, r"unknown path type None"),
        (
            {"type": "circle", "diameter": 2.0},
            r"unknown key\(s\) 'diameter' for a 'circle' path; allowed keys: .*radius",
        ),
        ({"type": "line", "length": 0.0}, r"line length must be a positive"),
        ({"type": "waypoints"}, r"needs 'points'"),
        ({"type": "circle", "radius": 1.0, "length": 3.0}, r"says length 3 m"),
    ],
)
def test_make_path_rejects_unknown_types_keys_and_bad_values(spec, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        make_path(spec)


def test_make_path_rejects_paths_tighter_than_c_max() -> None:
    with pytest.raises(ValueError, match=r"circle path is too tight: max \|curvature\| 5 1/m .* c_max = 2.9 1/m"):
        make_path({"type": "circle", "radius": 0.2}, c_max=2.9)
    with pytest.raises(ValueError, match="too tight"):
        make_path(circle(radius=0.2), c_max=2.9)
    # Exactly at the bound is allowed.
    assert make_path({"type": "circle", "radius": 1.0 / 2.9}, c_max=2.9).max_abs_curvature == pytest.approx(2.9)


def test_make_path_rejects_a_spec_of_the_wrong_kind() -> None:
    with pytest.raises(TypeError, match="spec"):
        make_path(3.0)  # type: ignore[arg-type]


def test_a_path_far_from_the_origin_is_refused_naming_the_bound() -> None:
    import gymnasium as gym

    from cfr_gym.paths.geometry import MAX_COORDINATE

    shapes.line(start=(MAX_COORDINATE - 10.0, 0.0))  # inside: its 5 m end at 1e5 - 5 m
    with pytest.raises(ValueError, match=r"within \+-100000 m of the origin, got a sample 1\.00003e\+06 m out"):
        shapes.line(start=(1e6 + 25.0, 0.0))
    with pytest.raises(ValueError, match=r"within \+-100000 m of the origin"):
        gym.make("CFRPathFollow-v1", path={"type": "sine", "start": [0.0, -2e5]})


def test_a_path_near_the_bound_follows_as_one_at_the_origin() -> None:
    # what the bound protects: the same open-loop run along a sine, at the origin and 70 km out
    import gymnasium as gym

    observations = []
    for start in ((0.0, 0.0), (7e4, -7e4)):
        env = gym.make("CFRPathFollow-v1", path={"type": "sine", "start": list(start)})
        obs, _ = env.reset(seed=3)
        for _ in range(200):
            obs, *_ = env.step(np.array([0.5, 0.0], dtype=np.float32))
        observations.append(obs)
    np.testing.assert_allclose(observations[0], observations[1], atol=1e-6)
