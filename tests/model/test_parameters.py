"""Robot parameter sets: the PCTR defaults, validation, and derived quantities."""

import math

import pytest

from cfr_gym.model.parameters import FrameParams, RobotParams, WheelLoopParams, filter_cutoff_for_speed
from cfr_gym.model.wheel_loop import pctr_robot


def test_thesis_values_are_the_defaults():
    frame, wheels = FrameParams(), WheelLoopParams()
    assert frame.wheel_radius == 0.073
    assert wheels.k_c == (95.7, 88.6, 93.0, 95.2)
    assert wheels.pi_zero == 11.0
    assert wheels.filter_cutoff == 20.5
    assert wheels.encoder_counts == 500
    assert wheels.supply_voltage == 24.0


def test_c_max_follows_from_psi_max_by_16():
    frame = FrameParams()
    assert frame.c_max == pytest.approx(2 * 0.6 / (0.5 * math.cos(0.6)))
    assert frame.c_max == pytest.approx(2.908, abs=1e-3)


def test_filter_cutoff_is_a_tenth_of_the_count_rate_96():
    assert filter_cutoff_for_speed(0.03, 0.073, 500) == pytest.approx(20.5, abs=0.1)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("length", 0.0, r"FrameParams.length must lie in \(0, inf\)"),
        ("half_track", -0.2, r"FrameParams.half_track must lie in \(0, inf\)"),
        ("wheel_radius", math.nan, r"FrameParams.wheel_radius"),
        ("bending_stiffness", math.inf, r"FrameParams.bending_stiffness"),
        ("psi_max", 1.6, r"FrameParams.psi_max must lie in \(0, 1.5708\)"),
        ("mass", 0, r"FrameParams.mass"),
        ("friction_coefficient", -1.0, r"FrameParams.friction_coefficient"),
    ],
)
def test_bad_frame_value_names_the_field_and_its_range(field, value, message):
    with pytest.raises(ValueError, match=message):
        FrameParams(**{field: value})


def test_deflection_stop_below_psi_max_is_refused():
    with pytest.raises(ValueError, match=r"deflection_stop must be at least psi_max"):
        FrameParams(psi_max=0.6, deflection_stop=0.5)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"k_c": (95.7, 88.6, 93.0)}, r"k_c must be a tuple of 4"),
        ({"k_c": (95.7, -1.0, 93.0, 95.2)}, r"k_c\[right_front\] must lie in \(0, inf\)"),
        ({"plant_poles": (12.6, 0.0, 14.0, 15.0)}, r"plant_poles\[right_front\]"),
        ({"encoder_counts": 0}, r"encoder_counts must be an integer >= 1"),
        ({"encoder_counts": 500.5}, r"encoder_counts must be an integer >= 1"),
        ({"filter_cutoff": 0.0}, r"filter_cutoff must lie in \(0, inf\)"),
        ({"supply_voltage": -24.0}, r"supply_voltage"),
        ({"target_overshoot": 1.5}, r"target_overshoot must lie in \(0, 1\)"),
    ],
)
def test_bad_wheel_loop_value_names_the_field_and_its_range(kwargs, message):
    with pytest.raises(ValueError, match=message):
        WheelLoopParams(**kwargs)


def test_unknown_keys_are_refused_by_name():
    with pytest.raises(ValueError, match=r"unknown FrameParams field\(s\) \['lenght'\]"):
        FrameParams.from_dict({"lenght": 0.5})
    with pytest.raises(ValueError, match=r"unknown robot parameter\(s\) \['massa'\]"):
        pctr_robot().replace(massa=3.0)


def test_replace_reaches_both_parts_and_validates():
    robot = pctr_robot().replace(mass=12.0, encoder_counts=1000)
    assert robot.frame.mass == 12.0
    assert robot.wheels.encoder_counts == 1000
    assert robot.wheels.encoder_step == pytest.approx(2 * math.pi / 1000)
    with pytest.raises(ValueError, match=r"FrameParams\.mass"):
        pctr_robot().replace(mass=-1.0)


def test_parameter_sets_are_frozen_and_hashable():
    robot = pctr_robot()
    with pytest.raises(AttributeError):
        robot.frame.length = 1.0  # type: ignore[misc]
    assert hash(robot) == hash(pctr_robot())


def test_path_following_loops_use_98():
    robot = pctr_robot().with_path_following_loops(0.1)
    assert robot.wheels.k_c == pytest.approx((168.3, 207.6, 163.2, 258.1))
    assert robot.wheels.filter_cutoff == pytest.approx(0.1 / 0.073 * 50)
    assert robot.wheels.plant_gains == pctr_robot().wheels.plant_gains


def test_uncalibrated_loops_have_no_si_gain():
    assert not RobotParams().wheels.is_calibrated
    with pytest.raises(ValueError, match="calibrate"):
        _ = RobotParams().wheels.k_c_si
