"""Robot files: the prototype loads, and every kind of invalid file is refused with its key."""

from __future__ import annotations

import dataclasses
import math
from importlib import resources
from pathlib import Path

import pytest

from twosr_mpc import ConfigError, load_robot
from twosr_mpc.config.params import parse_toml, robot_from_dict

PROTOTYPE = Path(str(resources.files("twosr_mpc.config.data").joinpath("prototype.toml")))


def _data() -> dict:
    return parse_toml(PROTOTYPE.read_bytes(), "prototype")


def test_default_robot_is_the_prototype(robot):
    g = robot.geometry
    assert (g.segment_length_m, g.middle_link_m, g.end_link_m) == (0.040, 0.030, 0.030)
    assert (g.block_side_m, g.wheel_radius_m, g.wheel_thickness_m) == (0.046, 0.010, 0.008)
    assert g.h1_m == pytest.approx(0.080)
    assert g.h2_m == pytest.approx(0.053)
    assert g.h3_m == pytest.approx(0.027)
    assert g.kappa_max_per_m == pytest.approx(2 * math.pi / 0.04)
    assert robot.thermal.melting_point_c == 62.0
    assert robot.tolerances.position_m == 0.002


def test_robot_is_frozen_and_hashable(robot):
    with pytest.raises(dataclasses.FrozenInstanceError, match="cannot assign"):
        robot.geometry.segment_length_m = 1.0  # type: ignore[misc]
    assert hash(robot) == hash(load_robot())


def test_explicit_path_equals_default(robot):
    assert load_robot(PROTOTYPE) == robot


def test_weights_are_inverse_tolerances(robot):
    w = robot.weights
    assert w[0] == w[1] == pytest.approx(1 / 0.002)
    assert w[2] == pytest.approx(1 / 0.02)
    assert w[3] == w[4] == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["geometry"].pop("segment_length_m"),
         "missing key 'geometry.segment_length_m'"),
        (lambda d: d.pop("motors"), "missing section 'motors'"),
        (lambda d: d["geometry"].update(segment_length_m="4 cm"),
         r"geometry.segment_length_m must be a number, got str"),
        (lambda d: d["geometry"].update(wheel_radius_m=-0.01), r"wheel_radius_m must be > 0"),
        (lambda d: d["geometry"].update(block_side_m=0), r"block_side_m must be > 0"),
        (lambda d: d["geometry"].update(block_side_m=True), r"block_side_m must be a number"),
        (lambda d: d["geometry"].update(segment_lenght_m=0.04), r"unknown key 'segment_lenght_m'"),
        (lambda d: d["spiral"].update(m=[1.5, 1.0]), r"spiral.m must be a list of 3 numbers"),
        (lambda d: d["spiral"].update(b_abs=[0.3, -0.1, 0.2]), r"spiral.b_abs\[1\] must be > 0"),
        (lambda d: d["thermal"].update(soft_setpoint_c=50.0),
         r"rigid_setpoint_c < melting_point_c"),
        (lambda d: d["thermal"].pop("coil_resistance_ohm"),
         "missing key 'thermal.coil_resistance_ohm'"),
        (lambda d: d["thermal"].update(metal_ambient_conductance_w_k=-0.01),
         r"thermal.metal_ambient_conductance_w_k must be > 0"),
        (lambda d: d["thermal"].update(outer_kp_a_per_k="fast"),
         r"thermal.outer_kp_a_per_k must be a number, got str"),
        (lambda d: d["thermal"].update(solidus_c=62.5), r"needs solidus_c < melting_point_c"),
        (lambda d: d["thermal"].update(warm_setpoint_c=61.0), r"warm_setpoint_c < solidus_c"),
        (lambda d: d["thermal"].update(warm_setpoint_c=20.0),
         r"rigid_setpoint_c < warm_setpoint_c"),
        (lambda d: d["thermal"].pop("warm_setpoint_c"), "missing key 'thermal.warm_setpoint_c'"),
        (lambda d: d["thermal"].update(ambient_c=-5.0), r"needs thermistor_min_c < ambient_c"),
        (lambda d: d["thermal"].update(soft_setpoint_c=90.0), r"both set-points inside"),
        (lambda d: d["thermal"].update(rod_diameter_m=0.0075),
         r"needs rod_diameter_m < tube_inner_diameter_m < tube_outer_diameter_m"),
        (lambda d: d["thermal"].update(wire_diameter_m=0.002), r"needs wire_diameter_m <"),
        (lambda d: d["thermal"].update(coil_resistance_ohm=6.0),
         r"coil_resistance_ohm <= circuit_resistance_ohm"),
        (lambda d: d["thermal"].update(supply_voltage_v=3.0),
         r"supply_voltage_v 3 cannot drive max_current_a 0.9"),
        (lambda d: d.update(name=3), r"name must be a string"),
        (lambda d: d.update(geometry=1.0), r"\[geometry\] must be a table"),
    ],
)
def test_invalid_robot_names_the_key(edit, message):
    data = _data()
    edit(data)
    with pytest.raises(ConfigError, match=message):
        robot_from_dict(data, "robot file test.toml")


def test_unreadable_files(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        load_robot(tmp_path / "missing.toml")
    with pytest.raises(ConfigError, match="is a directory"):
        load_robot(tmp_path)
    bad = tmp_path / "bad.toml"
    bad.write_text("[geometry\nsegment_length_m = 0.04\n")
    with pytest.raises(ConfigError, match=r"bad.toml: invalid TOML"):
        load_robot(bad)
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ConfigError, match="not UTF-8"):
        load_robot(binary)
    empty = tmp_path / "empty.toml"
    empty.write_text("")
    with pytest.raises(ConfigError, match="empty.toml: missing key 'name'"):
        load_robot(empty)


@pytest.mark.parametrize("bad", [True, "1", float("nan"), float("inf"), -1.0, 0.0, None])
def test_require_number_refuses_non_numbers_and_bounds(bad):
    from twosr_mpc.errors import InputError, require_number

    with pytest.raises(InputError, match=r"^speed must be a finite number > 0, got "):
        require_number(bad, "speed")


def test_require_number_accepts_numpy_and_the_bound_when_not_strict():
    import numpy as np

    from twosr_mpc.errors import require_number

    assert require_number(np.int64(3), "n") == 3.0
    assert require_number(0, "n", strict=False) == 0.0
