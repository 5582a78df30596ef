"""Path geometry for path following (``CFRPathFollow-v1`` and the controllers).

Every path is a :class:`Path`: a smooth directed planar curve stored as a dense arc-length table
(samples at most 5 mm apart holding s, x, y, unwrapped heading and signed curvature). One
representation serves every shape, copies straight into the batch arrays of the compiled kernels
(:meth:`Path.table`), and lets :meth:`Path.nearest` search only near the previous projection so
progress stays continuous even where a path crosses itself. Units: m, rad, 1/m.

Constructors: :func:`line`, :func:`circle`, :func:`sine`, :func:`waypoints` (cubic spline),
:func:`random_path` (seeded random curvature profile) and :func:`make_path` (from a name, a dict
description such as :meth:`Path.to_dict` produces, or a path).
"""

from cfr_gym.paths.geometry import MAX_SPACING, FrenetErrors, Path, wrap_angle
from cfr_gym.paths.shapes import (
    DEFAULT_C_MAX,
    check_curvature,
    circle,
    line,
    make_path,
    random_path,
    sine,
    waypoints,
)

__all__ = [
    "DEFAULT_C_MAX",
    "MAX_SPACING",
    "FrenetErrors",
    "Path",
    "check_curvature",
    "circle",
    "line",
    "make_path",
    "random_path",
    "sine",
    "waypoints",
    "wrap_angle",
]
