"""Robot parameters of the Partially Compliant Test Robot (PCTR).

Every default is marked **thesis** (stated in Albiston 2003) or **assumed** (chosen to be
physically plausible for a robot of this build; the thesis's appendix B and tables 2-4 are
lost). A user with the real numbers replaces the field.

The parameter sets are frozen dataclasses, validated on construction: a value outside its
allowed range raises :class:`ValueError` naming the field and the range. Derived quantities
(``c_max``, normal load, ...) are properties, never stored fields.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field, fields, replace
from typing import Any

WHEEL_NAMES: tuple[str, str, str, str] = ("left_front", "right_front", "left_rear", "right_rear")
"""Wheel order used by every per-wheel array in cfr-gym: LF, RF, LR, RR."""

STANDARD_GRAVITY = 9.80665
"""[m/s^2]"""


def _require(name: str, value: float, low: float, high: float, *, low_open: bool, high_open: bool) -> None:
    """Raise ``ValueError`` naming ``name`` unless ``value`` lies in the stated interval."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    ok = math.isfinite(value)
    ok = ok and (value > low if low_open else value >= low)
    ok = ok and (value < high if high_open else value <= high)
    if not ok:
        left = "(" if low_open else "["
        right = ")" if high_open else "]"
        raise ValueError(f"{name} must lie in {left}{low:g}, {high:g}{right}, got {value!r}")


def per_wheel(values: Iterable[float]) -> tuple[float, float, float, float]:
    """``values`` as one entry per wheel, ordered as :data:`WHEEL_NAMES` (there must be four)."""
    left_front, right_front, left_rear, right_rear = values
    return left_front, right_front, left_rear, right_rear


def _positive(name: str, value: float) -> None:
    _require(name, value, 0.0, math.inf, low_open=True, high_open=True)


def _per_wheel(name: str, values: tuple[float, ...]) -> None:
    if not isinstance(values, tuple) or len(values) != 4:
        raise ValueError(f"{name} must be a tuple of 4 values ordered {WHEEL_NAMES}, got {values!r}")


def _reject_unknown(cls: type, kwargs: dict[str, Any]) -> None:
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(kwargs) - known)
    if unknown:
        raise ValueError(f"unknown {cls.__name__} field(s) {unknown}; allowed: {sorted(known)}")


@dataclass(frozen=True)
class FrameParams:
    """Geometry, stiffness and mass of the two-axle compliant frame.

    Attributes:
        length: ``l`` [m], arc length of the frame strip between the axle midpoints (assumed 0.50).
        half_track: ``a`` [m], axle midpoint to each wheel's contact point (assumed 0.20).
        wheel_radius: ``r_w`` [m] (thesis (96): 0.073).
        bending_stiffness: ``EI`` [N m^2] of the spring-steel strip (assumed 1.5: E = 200 GPa,
            a strip of about 50 mm x 1.22 mm; chosen with ``mass`` so that the steady tightest turn,
            c_max at 0.3 m/s, asks at most 0.85 mu N of any wheel on the loaded model, see
            docs/model.md; physics v2 took 2.0, which its unloaded wheels allowed).
        psi_max: largest deflection angle ``psi`` [rad] the steering may command (assumed 0.6,
            giving c_max of about 2.9 1/m; a tighter bound makes the thesis's figure-20 start
            saturate the curvature).
        deflection_stop: [rad] the mechanical limit of either axle's deflection ``delta`` relative
            to the chord (assumed 0.9). Wheel set-points that would bend the frame further make
            the wheels slip instead; the lost motion is reported as slip.
        mass: [kg] whole robot (assumed 12); each wheel carries a quarter, and the mass is lumped
            at the wheels (a yaw inertia of ``(m/2) a^2`` per axle), so each wheel's contact carries
            ``m/4`` along and across the wheel.
        friction_coefficient: ``mu`` wheel-ground (assumed 0.6, an indoor floor).
    """

    length: float = 0.50
    half_track: float = 0.20
    wheel_radius: float = 0.073
    bending_stiffness: float = 1.5
    psi_max: float = 0.6
    deflection_stop: float = 0.9
    mass: float = 12.0
    friction_coefficient: float = 0.6

    def __post_init__(self) -> None:
        for name in ("length", "half_track", "wheel_radius", "bending_stiffness", "mass", "friction_coefficient"):
            _positive(f"FrameParams.{name}", getattr(self, name))
        _require("FrameParams.psi_max", self.psi_max, 0.0, math.pi / 2, low_open=True, high_open=True)
        _require("FrameParams.deflection_stop", self.deflection_stop, 0.0, math.pi / 2, low_open=True, high_open=True)
        if self.deflection_stop < self.psi_max:
            raise ValueError(
                f"FrameParams.deflection_stop must be at least psi_max={self.psi_max:g} rad, "
                f"got {self.deflection_stop!r}"
            )

    @property
    def c_max(self) -> float:
        """Largest equivalent curvature [1/m]: ``2 psi_max / (l cos psi_max)`` from (16)."""
        return 2.0 * self.psi_max / (self.length * math.cos(self.psi_max))

    @property
    def normal_load_per_wheel(self) -> float:
        """``N`` [N]: a quarter of the robot's weight."""
        return self.mass * STANDARD_GRAVITY / 4.0

    @property
    def traction_limit_per_wheel(self) -> float:
        """``mu N`` [N]: the largest ground force a wheel can transmit without slipping."""
        return self.friction_coefficient * self.normal_load_per_wheel

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> FrameParams:
        """Build from a mapping, rejecting unknown keys by name."""
        _reject_unknown(cls, values)
        return cls(**values)


@dataclass(frozen=True)
class WheelLoopParams:
    """The four low-level wheel-speed loops of chapter V (figure 9).

    Per wheel: ``omega_desired -> G_C -> saturation -> G_P -> Theta -> encoder -> G_F -> d/dt``.

    .. math::
        G_P(s) = \\frac{b}{s (s + p)}, \\qquad
        G_C(s) = K_C \\frac{s + z}{s}\\ (99), \\qquad
        G_F(s) = \\frac{\\omega_f^2}{(s + \\omega_f)^2}\\ (97)

    Attributes:
        plant_poles: ``p`` [1/s] per wheel, the non-zero plant pole at ``-p`` (thesis: "0 and
            about -12.6", step tests 12.6 to about 15; the spread over the four wheels is assumed).
        plant_gains: ``b`` [rad/(V s^2)] per wheel. Not recoverable from the thesis; ``None``
            (the default) means "calibrate": see :func:`cfr_gym.model.wheel_loop.calibrate_wheel_loops`.
        k_c: ``K_C`` per wheel in the thesis's own (unstated) units (thesis: 95.7, 88.6, 93.0, 95.2).
        k_c_scale: [V s/rad per thesis unit] converts ``k_c`` to SI: ``K_C[V/(rad/s)] = k_c_scale * k_c``.
            ``None`` (the default) means "calibrate".
        pi_zero: ``z`` [1/s], the PI zero at ``-z`` (thesis (99): 11).
        filter_cutoff: ``omega_f`` [rad/s] of the encoder filter (thesis (96), (97): 20.5).
        encoder_counts: counts per wheel revolution (thesis: 500).
        supply_voltage: [V] motor voltage saturation (thesis: 24 V motors; the limit is assumed).
        no_load_speed: [rad/s] mean wheel speed at full voltage, used only to calibrate
            ``k_c_scale`` (assumed 10 rad/s, 0.73 m/s, well above u_max = 0.3 m/s).
        target_overshoot: closed-loop overshoot to a speed step that calibration reproduces
            (thesis ch. V: about 5 %).
        wheel_inertia: ``J_w`` [kg m^2], rotor, gearbox and wheel inertia reflected at the wheel
            axle (assumed 0.004: a rotor of about 4e-6 kg m^2 behind a 30:1 gearbox). It does not
            change the rolling plant (calibrated as a whole); with the mass it splits the plant's
            inertia into motor and robot and so fixes the motor constants in SI units (see
            :mod:`cfr_gym.model.motor`).
        holding_brake_torque: [N m] at the wheel axle, what each wheel's holding brake holds
            (assumed 2.0, above the 1.29 N m of the tyre's grip ``mu N r_w`` at mu = 0.6). The firmware
            sets the brake and switches the drive off when a wheel's set-point is zero and it turns
            slower than one count per 0.1 s, and releases it on the next non-zero set-point; a
            braked wheel stands still while the load on it stays within this torque. 0: no brake,
            a parked wheel's PI keeps holding it (which hunts a count on quantised encoders).
    """

    plant_poles: tuple[float, float, float, float] = (12.6, 13.4, 14.2, 15.0)
    plant_gains: tuple[float, float, float, float] | None = None
    k_c: tuple[float, float, float, float] = (95.7, 88.6, 93.0, 95.2)
    k_c_scale: float | None = None
    pi_zero: float = 11.0
    filter_cutoff: float = 20.5
    encoder_counts: int = 500
    supply_voltage: float = 24.0
    no_load_speed: float = 10.0
    target_overshoot: float = 0.05
    wheel_inertia: float = 0.004
    holding_brake_torque: float = 2.0

    def __post_init__(self) -> None:
        _per_wheel("WheelLoopParams.plant_poles", self.plant_poles)
        _per_wheel("WheelLoopParams.k_c", self.k_c)
        for i, name in enumerate(WHEEL_NAMES):
            _positive(f"WheelLoopParams.plant_poles[{name}]", self.plant_poles[i])
            _positive(f"WheelLoopParams.k_c[{name}]", self.k_c[i])
        if self.plant_gains is not None:
            _per_wheel("WheelLoopParams.plant_gains", self.plant_gains)
            for i, name in enumerate(WHEEL_NAMES):
                _positive(f"WheelLoopParams.plant_gains[{name}]", self.plant_gains[i])
        if self.k_c_scale is not None:
            _positive("WheelLoopParams.k_c_scale", self.k_c_scale)
        for name in ("pi_zero", "filter_cutoff", "supply_voltage", "no_load_speed", "wheel_inertia"):
            _positive(f"WheelLoopParams.{name}", getattr(self, name))
        _require(
            "WheelLoopParams.holding_brake_torque", self.holding_brake_torque, 0.0, math.inf,
            low_open=False, high_open=True,
        )  # fmt: skip
        if isinstance(self.encoder_counts, bool) or not isinstance(self.encoder_counts, int) or self.encoder_counts < 1:
            raise ValueError(f"WheelLoopParams.encoder_counts must be an integer >= 1, got {self.encoder_counts!r}")
        _require("WheelLoopParams.target_overshoot", self.target_overshoot, 0.0, 1.0, low_open=True, high_open=True)

    @property
    def is_calibrated(self) -> bool:
        """True when plant gains and the K_C unit scale are set (no calibration pending)."""
        return self.plant_gains is not None and self.k_c_scale is not None

    @property
    def encoder_step(self) -> float:
        """Wheel angle of one encoder count [rad]: ``2 pi / counts``."""
        return 2.0 * math.pi / self.encoder_counts

    @property
    def k_c_si(self) -> tuple[float, float, float, float]:
        """``K_C`` per wheel in SI [V/(rad/s)]. Requires a calibrated parameter set."""
        if self.k_c_scale is None:
            raise ValueError("WheelLoopParams.k_c_scale is None: calibrate the wheel loops first")
        return per_wheel(self.k_c_scale * k for k in self.k_c)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> WheelLoopParams:
        """Build from a mapping (lists become tuples), rejecting unknown keys by name."""
        _reject_unknown(cls, values)
        cleaned: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
        return cls(**cleaned)


def filter_cutoff_for_speed(speed: float, wheel_radius: float, encoder_counts: int) -> float:
    """Encoder-filter cutoff ``omega_f`` [rad/s] for a target speed (96), (97).

    One tenth of the encoder count rate at ``speed`` [m/s]:
    ``omega_f = (speed / r_w) * counts / 10``; 0.03 m/s on the PCTR gives 20.5 rad/s.
    """
    _positive("speed", speed)
    return speed / wheel_radius * encoder_counts / 10.0


@dataclass(frozen=True)
class RobotParams:
    """The whole robot: frame plus wheel loops. ``RobotParams()`` is the PCTR (uncalibrated loops)."""

    frame: FrameParams = field(default_factory=FrameParams)
    wheels: WheelLoopParams = field(default_factory=WheelLoopParams)

    def __post_init__(self) -> None:
        if not isinstance(self.frame, FrameParams):
            raise ValueError(f"RobotParams.frame must be a FrameParams, got {type(self.frame).__name__}")
        if not isinstance(self.wheels, WheelLoopParams):
            raise ValueError(f"RobotParams.wheels must be a WheelLoopParams, got {type(self.wheels).__name__}")

    @property
    def max_wheel_speed(self) -> float:
        """Largest wheel-speed set-point the simulator accepts [rad/s]: 1.5 x the no-load speed."""
        return 1.5 * self.wheels.no_load_speed

    @property
    def max_speed(self) -> float:
        """Largest speed command ``|u|`` [m/s] the simulator accepts: ``r_w`` x max wheel speed."""
        return self.frame.wheel_radius * self.max_wheel_speed

    def with_path_following_loops(self, s_des: float) -> RobotParams:
        """The thesis's path-following wheel loops for a desired path speed ``s_des`` [m/s] (98).

        ``K_C`` grows linearly with ``s_des`` (LF 1683, RF 2076, LR 1632, RR 2581 times s_des) and
        ``omega_f`` is set for the same speed (96). The plant and the K_C unit scale are kept.
        """
        _positive("s_des", s_des)
        k_c = per_wheel(g * s_des for g in (1683.0, 2076.0, 1632.0, 2581.0))
        omega_f = filter_cutoff_for_speed(s_des, self.frame.wheel_radius, self.wheels.encoder_counts)
        return replace(self, wheels=replace(self.wheels, k_c=k_c, filter_cutoff=omega_f))

    def replace(self, **changes: Any) -> RobotParams:
        """A copy with ``frame.*`` / ``wheels.*`` fields changed, e.g. ``replace(mass=12.0)``.

        Unknown names raise ``ValueError`` naming them. Changing a wheel-loop field keeps the
        existing calibration; call :func:`cfr_gym.model.wheel_loop.calibrate_wheel_loops` to redo it.
        """
        frame_names = {f.name for f in fields(FrameParams)}
        wheel_names = {f.name for f in fields(WheelLoopParams)}
        unknown = sorted(set(changes) - frame_names - wheel_names)
        if unknown:
            raise ValueError(f"unknown robot parameter(s) {unknown}; allowed: {sorted(frame_names | wheel_names)}")
        frame = replace(self.frame, **{k: v for k, v in changes.items() if k in frame_names})
        wheels = replace(self.wheels, **{k: v for k, v in changes.items() if k in wheel_names})
        return RobotParams(frame=frame, wheels=wheels)
