"""Top-down drawing of the compliant-framed robot, in the style of Gymnasium classic control.

The environments describe one frame as a :class:`RenderScene` (plain data: poses, deflections,
optional path / goal / trail / odometry, a few lines of text and the view window) and hand it to
a :class:`Renderer`, which draws it with pygame either off screen (``"rgb_array"``: an
``(height, width, 3)`` ``uint8`` array comes back) or into a window (``"human"``).

Geometry (world coordinates in metres, x right, y up). The equivalent centre ``O`` sits at
``(x, y)`` and the chord joining the axle midpoints has heading ``phi``; with
``t = (cos phi, sin phi)`` and the chord length ``d = chord_length(delta_f, delta_r, l)``:

* rear axle midpoint ``P_r = O - (d/2) t``, front axle midpoint ``P_f = O + (d/2) t``;
* the front axle is perpendicular to heading ``phi + delta_f``, the rear one to ``phi + delta_r``;
  each is a segment of half length ``a`` about its midpoint, the left wheel at ``+a`` along the
  axle normal ``(-sin h, cos h)``, the right wheel at ``-a``; a wheel is drawn as a thick segment
  of length ``2 r_w`` along the axle heading ``h``;
* the strip is the cubic beam shape in the chord frame: for ``xi`` in [0, 1] (rear to front) the
  along-chord coordinate is ``-d/2 + xi d`` and the lateral offset is
  ``w(xi) = d (delta_r xi (1 - xi)^2 - delta_f xi^2 (1 - xi))``, whose slope is ``delta_r`` at the
  rear end and ``delta_f`` at the front end.

World to pixel: ``pixels_per_metre = width / (2 view_half_width)``; the view centre maps to the
image centre and y flips (pixel rows grow downwards).

pygame is imported only when a :class:`Renderer` is built, so the rest of cfr-gym works without
it; everything geometric here (:func:`robot_geometry`, :func:`world_to_pixel`,
:func:`follow_view`) is pure NumPy.
"""

from __future__ import annotations

import math
import os
import sys
import warnings
from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium.error import DependencyNotInstalled
from numpy.typing import ArrayLike, NDArray

from cfr_gym.model.kinematics import chord_length
from cfr_gym.model.parameters import FrameParams

if TYPE_CHECKING:  # pragma: no cover - typing only; pygame is an optional dependency
    import pygame

FloatArray = NDArray[np.float64]
Color = tuple[int, int, int]

RENDER_MODES: tuple[str, ...] = ("rgb_array", "human")
"""The render modes a :class:`Renderer` accepts (Gymnasium's ``metadata["render_modes"]``)."""

# Colours (RGB). The grid is much lighter than the trail so the two never look alike.
BACKGROUND: Color = (255, 255, 255)
GRID_COLOR: Color = (232, 232, 232)
AXES_COLOR: Color = (165, 165, 165)
PATH_COLOR: Color = (30, 90, 220)
REFERENCE_COLOR: Color = (10, 40, 140)
TRAIL_COLOR: Color = (180, 180, 180)
GOAL_COLOR: Color = (0, 155, 60)
FRAME_COLOR: Color = (70, 70, 70)
AXLE_COLOR: Color = (0, 0, 0)
WHEEL_COLOR: Color = (139, 0, 0)
ODOMETRY_COLOR: Color = (255, 140, 0)
TEXT_COLOR: Color = (0, 0, 0)

GRID_SPACING = 0.5
"""[m] spacing of the background grid (doubled while it would be denser than 6 px)."""

STRIP_POINTS = 20
"""Points of the polyline that draws the bent frame strip."""

FOLLOW_FRACTION = 0.6
"""Fraction of the view (about its centre) the robot may roam before :func:`follow_view` recentres."""

# Sizes in metres, so that the drawing scales with the zoom; each has a pixel floor so that a
# zoomed-out view still shows every part.
_FRAME_WIDTH_M, _FRAME_WIDTH_MIN_PX = 0.03, 3.0
_AXLE_WIDTH_M, _AXLE_WIDTH_MIN_PX = 0.015, 2.0
_WHEEL_WIDTH_M, _WHEEL_WIDTH_MIN_PX = 0.05, 4.0
_PATH_WIDTH_M, _PATH_WIDTH_MIN_PX = 0.012, 2.0
_TRAIL_WIDTH_PX = 2.0
_ODOMETRY_RADIUS_M, _ODOMETRY_TICK_M = 0.05, 0.14
_GOAL_ARROW_M = 0.25
_DOT_RADIUS_PX = 4


def _pose3(name: str, value: Any) -> tuple[float, float, float]:
    """``value`` as a ``(x, y, phi)`` tuple of floats; ``ValueError`` naming ``name`` otherwise."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (3,):
        raise ValueError(f"RenderScene.{name} must be (x, y, phi), got shape {arr.shape}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def _pair(name: str, value: Any) -> tuple[float, float]:
    """``value`` as a 2-tuple of floats; ``ValueError`` naming ``name`` otherwise."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (2,):
        raise ValueError(f"RenderScene.{name} must hold 2 numbers, got shape {arr.shape}")
    return (float(arr[0]), float(arr[1]))


def _polyline_xy(name: str, value: Any) -> FloatArray:
    """``value`` as an ``(N, 2)`` float array; ``ValueError`` naming ``name`` otherwise."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"RenderScene.{name} must have shape (N, 2), got {arr.shape}")
    return arr


# eq=False: the scene holds NumPy arrays, for which the generated __eq__/__hash__ would raise.
@dataclass(frozen=True, eq=False)
class RenderScene:
    """Everything needed to draw one frame: plain data, no environment objects.

    Poses, deflections and views are normalised to tuples of floats and polylines to float
    arrays on construction; malformed shapes raise ``ValueError`` naming the field.

    Attributes:
        pose: true ``(x [m], y [m], phi [rad])`` of the equivalent centre ``O``.
        deflection: ``(delta_f, delta_r)`` [rad], axle headings relative to the chord.
        frame: the frame geometry (``length``, ``half_track``, ``wheel_radius`` are used).
        odometry_pose: ``(x, y, phi)`` the robot believes it has; drawn as a small hollow orange
            marker with a heading tick. ``None``: not drawn.
        goal_pose: parking goal ``(x, y, phi)``; a green dot, a heading arrow and the success
            circle of radius ``goal_radius``. ``None``: not drawn.
        goal_radius: [m] success radius around the goal (drawn only with ``goal_pose``).
        path_xy: ``(M, 2)`` [m] polyline of the path to follow, drawn in blue.
        reference_xy: [m] the current nearest / reference point on the path (a dark blue dot).
        trail_xy: ``(K, 2)`` [m] past positions of ``O``, drawn in light grey.
        text: lines of text drawn top-left, e.g. ``("t = 3.2 s", "e = 0.41 m")``.
        view_center: [m] world point at the image centre.
        view_half_width: [m] from the view centre to the left / right image edge (> 0).
    """

    pose: tuple[float, float, float]
    deflection: tuple[float, float]
    frame: FrameParams
    odometry_pose: tuple[float, float, float] | None = None
    goal_pose: tuple[float, float, float] | None = None
    goal_radius: float = 0.02
    path_xy: np.ndarray | None = None
    reference_xy: tuple[float, float] | None = None
    trail_xy: np.ndarray | None = None
    text: tuple[str, ...] = ()
    view_center: tuple[float, float] = (0.0, 0.0)
    view_half_width: float = 3.5

    def __post_init__(self) -> None:
        # object.__setattr__ because the dataclass is frozen: normalising here means the drawing
        # code never has to cope with lists, 0-d arrays or NumPy scalars.
        set_ = object.__setattr__
        if not isinstance(self.frame, FrameParams):
            raise ValueError(f"RenderScene.frame must be a FrameParams, got {type(self.frame).__name__}")
        set_(self, "pose", _pose3("pose", self.pose))
        set_(self, "deflection", _pair("deflection", self.deflection))
        if self.odometry_pose is not None:
            set_(self, "odometry_pose", _pose3("odometry_pose", self.odometry_pose))
        if self.goal_pose is not None:
            set_(self, "goal_pose", _pose3("goal_pose", self.goal_pose))
        if not (math.isfinite(self.goal_radius) and self.goal_radius >= 0.0):
            raise ValueError(f"RenderScene.goal_radius must be finite and >= 0 m, got {self.goal_radius!r}")
        set_(self, "goal_radius", float(self.goal_radius))
        if self.path_xy is not None:
            set_(self, "path_xy", _polyline_xy("path_xy", self.path_xy))
        if self.reference_xy is not None:
            set_(self, "reference_xy", _pair("reference_xy", self.reference_xy))
        if self.trail_xy is not None:
            set_(self, "trail_xy", _polyline_xy("trail_xy", self.trail_xy))
        if isinstance(self.text, str):  # a bare string would otherwise be drawn one letter a line
            set_(self, "text", (self.text,))
        set_(self, "text", tuple(str(line) for line in self.text))
        set_(self, "view_center", _pair("view_center", self.view_center))
        if not (math.isfinite(self.view_half_width) and self.view_half_width > 0.0):
            raise ValueError(f"RenderScene.view_half_width must be finite and > 0 m, got {self.view_half_width!r}")
        set_(self, "view_half_width", float(self.view_half_width))


@dataclass(frozen=True, eq=False)
class RobotGeometry:
    """World coordinates [m] of the parts of the robot that get drawn.

    Attributes:
        rear_midpoint: ``(2,)`` rear axle midpoint ``P_r``.
        front_midpoint: ``(2,)`` front axle midpoint ``P_f``.
        strip: ``(STRIP_POINTS, 2)`` the bent strip from ``P_r`` (first row) to ``P_f`` (last row).
        axles: ``(2, 2, 2)`` ``[front, rear] x [left end, right end] x (x, y)``.
        wheels: ``(4, 2, 2)`` wheel segments in :data:`~cfr_gym.model.parameters.WHEEL_NAMES`
            order (LF, RF, LR, RR) ``x [back end, forward end] x (x, y)``.
    """

    rear_midpoint: FloatArray
    front_midpoint: FloatArray
    strip: FloatArray
    axles: FloatArray
    wheels: FloatArray


def robot_geometry(
    pose: ArrayLike, deflection: ArrayLike, frame: FrameParams, n_strip: int = STRIP_POINTS
) -> RobotGeometry:
    """Where the strip, axles and wheels of the robot lie, in world coordinates [m].

    Args:
        pose: ``(x [m], y [m], phi [rad])`` of the equivalent centre ``O`` (chord midpoint,
            chord heading).
        deflection: ``(delta_f, delta_r)`` [rad], axle headings relative to the chord.
        frame: uses ``length`` (strip arc length, for the chord), ``half_track`` and ``wheel_radius``.
        n_strip: number of polyline points on the strip (>= 2).

    Returns:
        The :class:`RobotGeometry`; see the module docstring for the formulas.
    """
    if n_strip < 2:
        raise ValueError(f"n_strip must be at least 2, got {n_strip}")
    x, y, phi = (float(v) for v in np.asarray(pose, dtype=np.float64))
    delta_f, delta_r = (float(v) for v in np.asarray(deflection, dtype=np.float64))
    d = float(chord_length(delta_f, delta_r, frame.length))
    centre = np.array([x, y])
    tangent = np.array([math.cos(phi), math.sin(phi)])
    normal = np.array([-math.sin(phi), math.cos(phi)])  # chord's left
    rear = centre - 0.5 * d * tangent
    front = centre + 0.5 * d * tangent

    xi = np.linspace(0.0, 1.0, n_strip)
    along = -0.5 * d + xi * d
    lateral = d * (delta_r * xi * (1.0 - xi) ** 2 - delta_f * xi**2 * (1.0 - xi))
    strip = centre + along[:, None] * tangent + lateral[:, None] * normal

    a, r_w = frame.half_track, frame.wheel_radius
    axles = np.empty((2, 2, 2))
    wheels = np.empty((4, 2, 2))
    for i, (mid, heading) in enumerate(((front, phi + delta_f), (rear, phi + delta_r))):
        axle_dir = np.array([math.cos(heading), math.sin(heading)])
        axle_normal = np.array([-math.sin(heading), math.cos(heading)])
        left, right = mid + a * axle_normal, mid - a * axle_normal
        axles[i] = (left, right)
        for j, hub in enumerate((left, right)):
            wheels[2 * i + j] = (hub - r_w * axle_dir, hub + r_w * axle_dir)
    return RobotGeometry(rear_midpoint=rear, front_midpoint=front, strip=strip, axles=axles, wheels=wheels)


def world_to_pixel(
    points: ArrayLike,
    view_center: tuple[float, float],
    view_half_width: float,
    width: int,
    height: int,
) -> FloatArray:
    """Pixel coordinates ``(column, row)`` of world points ``(..., 2)`` [m].

    ``pixels_per_metre = width / (2 view_half_width)``; ``view_center`` maps to
    ``(width / 2, height / 2)`` and the y axis flips because image rows grow downwards.
    Returned as floats (not rounded), same leading shape as ``points``.
    """
    pts = np.asarray(points, dtype=np.float64)
    ppm = width / (2.0 * view_half_width)
    col = 0.5 * width + (pts[..., 0] - view_center[0]) * ppm
    row = 0.5 * height - (pts[..., 1] - view_center[1]) * ppm
    return np.stack([col, row], axis=-1)


def follow_view(
    pose_xy: ArrayLike,
    current_center: tuple[float, float],
    half_width: float,
    half_height: float | None = None,
    inner_fraction: float = FOLLOW_FRACTION,
) -> tuple[float, float]:
    """View centre [m] that keeps the robot in view on long paths.

    The centre stays put while the robot is inside the middle ``inner_fraction`` of the view
    (``|x - cx| <= inner_fraction * half_width`` and likewise in y); once it leaves, the view
    jumps to centre on the robot. Jumping (rather than scrolling every frame) keeps the grid
    still most of the time, which is easier to watch.

    Args:
        pose_xy: ``(x, y)`` [m] of the robot (extra entries such as ``phi`` are ignored).
        current_center: ``(cx, cy)`` [m], the view centre now.
        half_width: [m] view centre to the left / right edge.
        half_height: [m] view centre to the top / bottom edge; ``None`` means ``half_width``
            (square image). For a ``W x H`` image it is ``half_width * H / W``.
        inner_fraction: in (0, 1], the part of the view the robot may roam.

    Returns:
        The new ``(cx, cy)``; the current one if the robot's position is not finite.
    """
    if not 0.0 < inner_fraction <= 1.0:
        raise ValueError(f"inner_fraction must lie in (0, 1], got {inner_fraction!r}")
    xy = np.asarray(pose_xy, dtype=np.float64).reshape(-1)
    cx, cy = float(current_center[0]), float(current_center[1])
    x, y = float(xy[0]), float(xy[1])
    if not (math.isfinite(x) and math.isfinite(y)):
        return (cx, cy)  # a diverged simulation should not throw the view to infinity
    hh = half_width if half_height is None else half_height
    inside = abs(x - cx) <= inner_fraction * half_width and abs(y - cy) <= inner_fraction * hh
    return (cx, cy) if inside else (x, y)


def _clip_segments(
    p0: FloatArray, p1: FloatArray, lo: tuple[float, float], hi: tuple[float, float]
) -> tuple[FloatArray, FloatArray]:
    """Liang-Barsky clipping of segments ``p0[i] -> p1[i]`` (pixels) to the box ``lo..hi``.

    Returns the visible parts only; segments with a non-finite end are dropped. Clipping before
    drawing matters because pygame converts coordinates to C ints (gfxdraw to 16-bit ones):
    a path kilometres off screen must neither overflow nor wrap around into view.
    """
    finite = np.all(np.isfinite(p0), axis=1) & np.all(np.isfinite(p1), axis=1)
    p0, p1 = p0[finite], p1[finite]
    delta = p1 - p0
    t_in = np.zeros(len(p0))
    t_out = np.ones(len(p0))
    keep = np.ones(len(p0), dtype=bool)
    for axis in (0, 1):
        for p, q in ((-delta[:, axis], p0[:, axis] - lo[axis]), (delta[:, axis], hi[axis] - p0[:, axis])):
            parallel = p == 0.0
            keep &= ~(parallel & (q < 0.0))  # parallel to this edge and wholly outside it
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(parallel, 0.0, q / np.where(parallel, 1.0, p))
            t_in = np.where(p < 0.0, np.maximum(t_in, ratio), t_in)
            t_out = np.where(p > 0.0, np.minimum(t_out, ratio), t_out)
    keep &= t_in <= t_out
    p0, delta, t_in, t_out = p0[keep], delta[keep], t_in[keep], t_out[keep]
    return p0 + t_in[:, None] * delta, p0 + t_out[:, None] * delta


def _import_pygame() -> ModuleType:
    """Import pygame (and its gfxdraw submodule) or say how to install it."""
    # pygame prints a banner on import; a training loop's log does not need it.
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
        import pygame.gfxdraw
    except ImportError as err:
        raise DependencyNotInstalled(
            'pygame is not installed; rendering needs it: run `pip install "cfr-gym[render]"`'
        ) from err
    return pygame


#: SDL's video drivers that draw nowhere a person can see
_WINDOWLESS_DRIVERS = ("offscreen", "dummy")
_warned_no_window = False


def _has_display() -> bool:
    """False on a Linux/BSD machine with neither an X11 nor a Wayland display to open a window on."""
    if not sys.platform.startswith(("linux", "freebsd", "openbsd", "netbsd")):
        return True  # macOS and Windows always have their own video driver
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _warn_no_window(reason: str) -> None:
    """Say once per process that ``render_mode="human"`` shows nothing."""
    global _warned_no_window
    if not _warned_no_window:
        _warned_no_window = True
        warnings.warn(
            f'render_mode="human" cannot open a window ({reason}): frames are drawn off screen and not '
            'shown; use render_mode="rgb_array" to get them as images',
            RuntimeWarning,
            stacklevel=4,
        )


def _init_display(pg: ModuleType) -> None:
    """``pygame.display.init()`` for a window, without SDL's stderr noise on a headless machine.

    Headless (no ``DISPLAY`` / ``WAYLAND_DISPLAY``, no ``SDL_VIDEODRIVER`` chosen by the user), SDL
    would probe X11 and Wayland, print "XDG_RUNTIME_DIR is invalid or not set" to stderr and fall
    back to its off-screen driver; it is given the off-screen driver straight away instead, and
    the user is warned (once) that there is no window.
    """
    if "SDL_VIDEODRIVER" not in os.environ and not _has_display():
        os.environ["SDL_VIDEODRIVER"] = "offscreen"
        try:
            pg.display.init()
        finally:
            del os.environ["SDL_VIDEODRIVER"]
        _warn_no_window("no display: DISPLAY and WAYLAND_DISPLAY are not set")
        return
    pg.display.init()
    driver = pg.display.get_driver()
    if driver in _WINDOWLESS_DRIVERS:
        _warn_no_window(f"SDL video driver {driver!r}")


class Renderer:
    """Draws :class:`RenderScene` frames with pygame.

    ``"rgb_array"`` draws on an off-screen surface and never touches the display, so it works
    headless; ``"human"`` opens a window on the first :meth:`render` and paces it at
    ``render_fps``.

    Args:
        render_mode: ``"rgb_array"`` or ``"human"``.
        width: image width [px].
        height: image height [px]; the scale is set by ``width`` alone, so a non-square image
            shows ``view_half_width * height / width`` metres above and below the centre.
        render_fps: frames per second the ``"human"`` window is paced at.

    Raises:
        ValueError: an unknown ``render_mode`` (the message lists the allowed ones) or a
            non-positive size / frame rate.
        gymnasium.error.DependencyNotInstalled: pygame is missing.
    """

    def __init__(self, render_mode: str, width: int = 600, height: int = 600, render_fps: int = 20) -> None:
        if render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be one of {RENDER_MODES}, got {render_mode!r}")
        for name, value in (("width", width), ("height", height), ("render_fps", render_fps)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        self.render_mode = render_mode
        self.width = width
        self.height = height
        self.render_fps = render_fps
        self._pg = _import_pygame()
        self._canvas: pygame.Surface = self._pg.Surface((width, height))
        self._window: pygame.Surface | None = None
        self._clock: pygame.time.Clock | None = None
        self._font: pygame.font.Font | None = None
        self._font_size = max(12, height // 32)
        # Set by each _draw: the scene being drawn and its scale [px/m], shared by the primitives.
        self._scene: RenderScene | None = None
        self._ppm = 1.0

    # ------------------------------------------------------------------ public API

    def render(self, scene: RenderScene) -> np.ndarray | None:
        """Draw ``scene``.

        Returns:
            ``"rgb_array"``: a fresh ``(height, width, 3)`` ``uint8`` RGB array.
            ``"human"``: ``None``, after showing the frame, handling the window's events and
            waiting so that frames come at most ``render_fps`` a second.
        """
        self._draw(scene)
        pg = self._pg
        if self.render_mode == "rgb_array":
            # surfarray indexes [column, row]; images are [row, column].
            return np.ascontiguousarray(np.transpose(pg.surfarray.array3d(self._canvas), (1, 0, 2)), dtype=np.uint8)
        if self._window is None:
            _init_display(pg)
            self._window = pg.display.set_mode((self.width, self.height))
            pg.display.set_caption("cfr-gym")
            self._clock = pg.time.Clock()
        self._window.blit(self._canvas, (0, 0))
        # Pumping the queue keeps the OS from flagging the window as hung; the env, not the
        # renderer, decides when an episode ends, so events are not acted upon.
        pg.event.pump()
        pg.display.flip()
        assert self._clock is not None
        self._clock.tick(self.render_fps)
        return None

    def close(self) -> None:
        """Close the window, if one is open. Safe to call any number of times."""
        if self._window is not None:
            # display.quit only: pygame.quit() would also shut the font module down under any
            # other Renderer alive in the process.
            self._pg.display.quit()
            self._window = None
            self._clock = None

    # ------------------------------------------------------------------ drawing

    def _draw(self, scene: RenderScene) -> None:
        """Paint ``scene`` onto the off-screen canvas, back to front."""
        self._scene = scene
        self._ppm = self.width / (2.0 * scene.view_half_width)
        self._canvas.fill(BACKGROUND)
        self._draw_grid(scene)
        if scene.path_xy is not None and len(scene.path_xy) >= 2:
            self._polyline(scene.path_xy, PATH_COLOR, max(_PATH_WIDTH_MIN_PX, _PATH_WIDTH_M * self._ppm))
        if scene.trail_xy is not None and len(scene.trail_xy) >= 2:
            self._polyline(scene.trail_xy, TRAIL_COLOR, _TRAIL_WIDTH_PX)
        if scene.goal_pose is not None:
            self._draw_goal(scene.goal_pose, scene.goal_radius)
        if scene.reference_xy is not None:
            self._dot(scene.reference_xy, REFERENCE_COLOR, _DOT_RADIUS_PX)
        self._draw_robot(scene)
        if scene.odometry_pose is not None:  # on top of the robot: it usually sits right on it
            self._draw_odometry(scene.odometry_pose)
        self._draw_text(scene.text)

    def _to_px(self, points: ArrayLike) -> FloatArray:
        s = self._scene
        assert s is not None, "_to_px is only called while drawing a scene"
        return world_to_pixel(points, s.view_center, s.view_half_width, self.width, self.height)

    def _draw_grid(self, scene: RenderScene) -> None:
        """Light grid every ``GRID_SPACING`` m, darker axes through the world origin."""
        pg = self._pg
        spacing = GRID_SPACING
        while spacing * self._ppm < 6.0:  # zoomed far out: coarsen rather than paint it solid grey
            spacing *= 2.0
        half_w = scene.view_half_width
        half_h = half_w * self.height / self.width
        cx, cy = scene.view_center
        for value in np.arange(math.ceil((cx - half_w) / spacing), math.floor((cx + half_w) / spacing) + 1) * spacing:
            col = round(float(self._to_px((value, cy))[0]))
            pg.draw.line(self._canvas, AXES_COLOR if value == 0.0 else GRID_COLOR, (col, 0), (col, self.height))
        for value in np.arange(math.ceil((cy - half_h) / spacing), math.floor((cy + half_h) / spacing) + 1) * spacing:
            row = round(float(self._to_px((cx, value))[1]))
            pg.draw.line(self._canvas, AXES_COLOR if value == 0.0 else GRID_COLOR, (0, row), (self.width, row))
        # Redraw the axes so that grid lines drawn after them do not cut through them.
        origin = self._to_px((0.0, 0.0))
        if 0.0 <= origin[0] <= self.width:
            col = round(float(origin[0]))
            pg.draw.line(self._canvas, AXES_COLOR, (col, 0), (col, self.height))
        if 0.0 <= origin[1] <= self.height:
            row = round(float(origin[1]))
            pg.draw.line(self._canvas, AXES_COLOR, (0, row), (self.width, row))

    def _draw_robot(self, scene: RenderScene) -> None:
        geom = robot_geometry(scene.pose, scene.deflection, scene.frame)
        ppm = self._ppm
        self._polyline(geom.strip, FRAME_COLOR, max(_FRAME_WIDTH_MIN_PX, _FRAME_WIDTH_M * ppm))
        for axle in geom.axles:
            self._polyline(axle, AXLE_COLOR, max(_AXLE_WIDTH_MIN_PX, _AXLE_WIDTH_M * ppm))
        for wheel in geom.wheels:
            self._polyline(wheel, WHEEL_COLOR, max(_WHEEL_WIDTH_MIN_PX, _WHEEL_WIDTH_M * ppm), round_joints=False)

    def _draw_goal(self, goal: tuple[float, float, float], radius: float) -> None:
        """Green dot, heading arrow and success circle of ``radius`` [m]."""
        gx, gy, gphi = goal
        self._circle((gx, gy), radius, GOAL_COLOR, 1.0)
        self._dot((gx, gy), GOAL_COLOR, _DOT_RADIUS_PX)
        tip = np.array([gx + _GOAL_ARROW_M * math.cos(gphi), gy + _GOAL_ARROW_M * math.sin(gphi)])
        head = 0.3 * _GOAL_ARROW_M
        barbs = [
            tip + head * np.array([math.cos(gphi + side * 2.6), math.sin(gphi + side * 2.6)]) for side in (1.0, -1.0)
        ]
        self._polyline(np.array([(gx, gy), tip]), GOAL_COLOR, 2.0)
        self._polyline(np.array([barbs[0], tip, barbs[1]]), GOAL_COLOR, 2.0)

    def _draw_odometry(self, pose: tuple[float, float, float]) -> None:
        """Hollow orange circle at the believed position with a tick along the believed heading."""
        ox, oy, ophi = pose
        self._circle((ox, oy), _ODOMETRY_RADIUS_M, ODOMETRY_COLOR, 2.0)
        tick = np.array([(ox, oy), (ox + _ODOMETRY_TICK_M * math.cos(ophi), oy + _ODOMETRY_TICK_M * math.sin(ophi))])
        self._polyline(tick, ODOMETRY_COLOR, 2.0)

    def _draw_text(self, lines: tuple[str, ...]) -> None:
        if not lines:
            return
        font = self._get_font()
        if font is None:
            return
        y = 6
        for line in lines:
            surface = font.render(line, True, TEXT_COLOR)
            self._canvas.blit(surface, (8, y))
            y += font.get_linesize()

    def _get_font(self) -> pygame.font.Font | None:
        """The text font, or ``None`` where pygame has no usable font support (text is skipped)."""
        pg = self._pg
        try:
            # Re-initialise if someone called pygame.quit() since: the old Font would be dead.
            if self._font is None or not pg.font.get_init():
                pg.font.init()
                self._font = pg.font.Font(None, self._font_size)
        except (ImportError, OSError, RuntimeError):  # RuntimeError covers pygame.error, NotImplementedError
            self._font = None
        return self._font

    # ------------------------------------------------------------------ primitives (world coordinates)

    def _polyline(self, points_xy: ArrayLike, color: Color, width_px: float, round_joints: bool = True) -> None:
        """Anti-aliased polyline through world points, ``width_px`` pixels thick, clipped to the view."""
        px = self._to_px(points_xy)
        if len(px) < 2:
            return
        margin = width_px + 2.0
        q0, q1 = _clip_segments(px[:-1], px[1:], (-margin, -margin), (self.width + margin, self.height + margin))
        gfx = self._pg.gfxdraw
        half = 0.5 * width_px
        for a, b in zip(q0, q1, strict=True):
            direction = b - a
            length = math.hypot(direction[0], direction[1])
            if width_px <= 1.0:
                self._pg.draw.aaline(self._canvas, color, a, b)
                continue
            if length < 1e-9:
                continue
            offset = np.array([-direction[1], direction[0]]) * (half / length)
            quad = [tuple(p) for p in np.rint([a + offset, b + offset, b - offset, a - offset]).astype(int)]
            gfx.filled_polygon(self._canvas, quad, color)
            gfx.aapolygon(self._canvas, quad, color)
        if round_joints and width_px > 2.0:
            # Fill the wedge-shaped gaps that thick segments leave at the bends.
            r = max(1, round(half - 0.5))
            for p in px[1:-1]:
                if (
                    np.all(np.isfinite(p))
                    and -margin <= p[0] <= self.width + margin
                    and -margin <= p[1] <= self.height + margin
                ):
                    gfx.filled_circle(self._canvas, round(float(p[0])), round(float(p[1])), r, color)

    def _circle(self, centre_xy: tuple[float, float], radius_m: float, color: Color, width_px: float) -> None:
        """Outline of a circle of ``radius_m`` [m], drawn as a clipped polyline.

        As a polyline it needs no special case for circles far larger than the image (a big
        success radius while zoomed in), which gfxdraw's 16-bit coordinates could not take.
        """
        radius_px = radius_m * self._ppm
        if not (math.isfinite(radius_px) and radius_px >= 0.5):
            return
        n = int(min(256, max(16, 2.0 * math.pi * radius_px / 4.0)))
        angle = np.linspace(0.0, 2.0 * math.pi, n + 1)
        ring = np.column_stack([centre_xy[0] + radius_m * np.cos(angle), centre_xy[1] + radius_m * np.sin(angle)])
        self._polyline(ring, color, width_px, round_joints=False)

    def _dot(self, centre_xy: tuple[float, float], color: Color, radius_px: int) -> None:
        """Filled anti-aliased dot of ``radius_px`` pixels; skipped when off the image."""
        col, row = self._to_px(centre_xy)
        if not (-radius_px <= col <= self.width + radius_px and -radius_px <= row <= self.height + radius_px):
            return  # also catches NaN: every comparison with NaN is False
        c, r = round(float(col)), round(float(row))
        self._pg.gfxdraw.filled_circle(self._canvas, c, r, radius_px, color)
        self._pg.gfxdraw.aacircle(self._canvas, c, r, radius_px, color)
