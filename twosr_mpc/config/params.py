"""Robot parameters: frozen dataclasses loaded from a TOML file and validated on load.

The prototype robot of the paper ships as ``models/prototype.toml`` and is what
:func:`load_robot` returns when no path is given. Every key carries its unit in its name.
Validation is declarative: each field says what it must be (a positive length, a probability,
a tuple of three positive numbers, ...), and a file that breaks a rule is refused with one line
naming the key, e.g. ``robot file prototype.toml: [geometry] segment_length_m must be > 0``.
Every table and key is required, but for the ``[variation]`` and ``[sensors]`` tables: without
them a robot has :data:`DEFAULT_VARIATION` and :data:`DEFAULT_SENSORS` (given, every key of a
table is required).
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from twosr_mpc.errors import ConfigError, short_repr

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = [
    "Geometry",
    "Motors",
    "Thermal",
    "SegmentNodes",
    "Variation",
    "DEFAULT_VARIATION",
    "Sensors",
    "DEFAULT_SENSORS",
    "Tolerances",
    "Spiral",
    "KinematicsParams",
    "Robot",
    "load_robot",
    "load_toml",
    "robot_from_dict",
    "robot_as_dict",
    "DEFAULT_ROBOT_FILE",
    "MAX_MAGNITUDE",
    "MIN_POSITIVE",
    "ABSOLUTE_ZERO_C",
    "MAX_FILE_BYTES",
    "CONTROL_PERIOD_S",
]

DEFAULT_ROBOT_FILE = "prototype.toml"

#: The control period (s) of the robot's board, 50 Hz: the default of every plant
#: (``PlantOptions.dt_s``), whose period controllers receive. The one place it is written.
CONTROL_PERIOD_S = 0.02

#: Every number in a robot file is at most this in magnitude, and every positive one at least
#: MIN_POSITIVE: the file is in SI units (the key names say which), where the prototype's values
#: lie between 1e-4 and 3e4; a value outside [1e-9, 1e9] is a typo or a unit mistake, and would
#: overflow the models or stall them (a substep of 1e-300 s).
MAX_MAGNITUDE = 1e9
MIN_POSITIVE = 1e-9
#: Integer keys (bits, counts, sections) are from 1 to this.
MAX_COUNT = 1 << 24
#: Temperatures (keys ending in ``_c``) must be above absolute zero.
ABSOLUTE_ZERO_C = -273.15
#: Largest robot or suite file read (bytes); the shipped ones are below 10 kB.
MAX_FILE_BYTES = 1 << 20
#: Shortest thermal substep (s): 200 substeps a 0.02 s control period. The thermal model's
#: results move by < 0.1 % from 0.02 s to 0.05 s substeps, so a shorter one only costs time.
MIN_SUBSTEP_S = 1e-4
#: Most axial sections of a segment in the nodal plant ([segment_nodes] sections): the cost of a
#: step grows with them, and beyond a few tens the explicit axial conduction needs a shorter
#: substep anyway (see SegmentNodes).
MAX_SECTIONS = 64


def _rule(kind: str, **extra: Any) -> Any:
    """A dataclass field with a validation rule attached (no default: every key is required)."""
    return field(metadata={"rule": kind, **extra})


def _positive() -> Any:
    return _rule("positive")


def _real() -> Any:
    return _rule("real")


def _temperature() -> Any:
    return _rule("temperature")


def _count() -> Any:
    return _rule("count")


@dataclass(frozen=True)
class Geometry:
    """Lengths of the fibre and the locomotion units (LUs), in metres."""

    segment_length_m: float = _positive()
    middle_link_m: float = _positive()
    end_link_m: float = _positive()
    block_side_m: float = _positive()
    wheel_radius_m: float = _positive()
    wheel_thickness_m: float = _positive()

    @property
    def h1_m(self) -> float:
        """Distance along the LU axis from the fibre end to the lateral wheel (eq. 5)."""
        return self.end_link_m + self.block_side_m + self.wheel_thickness_m / 2.0

    @property
    def h2_m(self) -> float:
        """Distance along the LU axis from the fibre end to the side wheel (eq. 5)."""
        return self.end_link_m + self.block_side_m / 2.0

    @property
    def h3_m(self) -> float:
        """Lateral offset of the side wheel from the LU axis (eq. 5)."""
        return (self.block_side_m + self.wheel_thickness_m) / 2.0

    @property
    def kappa_max_per_m(self) -> float:
        """Curvature limit of one soft segment bent by one LU (Cases 1-2): 2 pi / l."""
        return 2.0 * math.pi / self.segment_length_m

    @property
    def kappa_max_both_per_m(self) -> float:
        """Curvature limit when both segments are soft (Case 3): pi / l."""
        return math.pi / self.segment_length_m


@dataclass(frozen=True)
class Motors:
    """Wheel-motor limits."""

    max_wheel_speed_rad_s: float = _positive()
    max_wheel_accel_rad_s2: float = _positive()
    encoder_counts_per_rev: int = _count()


@dataclass(frozen=True)
class Thermal:
    """Figures of the variable-stiffness segments' heating and cooling.

    The first group is the paper's (set-points, targets, thermistor range); the rest describes one
    segment's construction, materials, heater circuit and cascaded PI controller, used by
    :mod:`twosr_mpc.model.thermal`. ``melting_point_c`` is the liquidus (fully molten above it) and
    ``solidus_c`` the end of solidification (fully solid below it). ``warm_setpoint_c`` (below the
    solidus) keeps a segment solid but warm, ready to melt: the MPC holds a segment that must still
    anchor the other's bend there while it heats.
    """

    melting_point_c: float = _temperature()
    soft_setpoint_c: float = _temperature()
    rigid_setpoint_c: float = _temperature()
    warm_setpoint_c: float = _temperature()
    ambient_c: float = _temperature()
    melt_time_s: float = _positive()
    solidify_time_s: float = _positive()
    thermistor_min_c: float = _temperature()
    thermistor_max_c: float = _temperature()
    thermistor_min_v: float = _real()
    thermistor_max_v: float = _real()
    # the board's reading of the thermistor channel
    adc_bits: int = _count()
    adc_reference_v: float = _positive()
    thermistor_noise_v: float = _rule("nonnegative")
    # construction of one segment (its length is geometry.segment_length_m)
    rod_diameter_m: float = _positive()
    tube_inner_diameter_m: float = _positive()
    tube_outer_diameter_m: float = _positive()
    wire_diameter_m: float = _positive()
    # materials
    solidus_c: float = _temperature()
    metal_density_kg_m3: float = _positive()
    metal_specific_heat_j_kg_k: float = _positive()
    metal_latent_heat_j_kg: float = _positive()
    silicone_density_kg_m3: float = _positive()
    silicone_specific_heat_j_kg_k: float = _positive()
    silicone_conductivity_w_m_k: float = _positive()
    coil_heat_capacity_j_k: float = _positive()
    # heat transfer
    coil_metal_conductance_w_k: float = _positive()
    metal_ambient_conductance_w_k: float = _positive()
    thermistor_time_constant_s: float = _positive()
    # heater circuit
    circuit_resistance_ohm: float = _positive()
    coil_resistance_ohm: float = _positive()
    resistance_ref_c: float = _temperature()
    coil_tempco_per_k: float = _positive()
    driver_time_constant_s: float = _positive()
    supply_voltage_v: float = _positive()
    max_current_a: float = _positive()
    # cascaded PI controller
    inner_kp_v_per_a: float = _positive()
    inner_ki_v_per_a_s: float = _positive()
    outer_kp_a_per_k: float = _positive()
    outer_ki_a_per_k_s: float = _positive()
    outer_tracking_time_s: float = _positive()
    max_substep_s: float = _positive()

    def _check(self, where: str) -> None:
        if not self.rigid_setpoint_c < self.melting_point_c < self.soft_setpoint_c:
            raise ConfigError(
                f"{where}: [thermal] needs rigid_setpoint_c < melting_point_c < soft_setpoint_c"
            )
        if not self.rigid_setpoint_c < self.warm_setpoint_c < self.solidus_c:
            raise ConfigError(
                f"{where}: [thermal] needs rigid_setpoint_c < warm_setpoint_c < solidus_c (a "
                f"segment kept warm stays solid)"
            )
        if not self.thermistor_min_c < self.thermistor_max_c:
            raise ConfigError(f"{where}: [thermal] needs thermistor_min_c < thermistor_max_c")
        if not self.thermistor_min_v < self.thermistor_max_v:
            raise ConfigError(f"{where}: [thermal] needs thermistor_min_v < thermistor_max_v")
        if not (0.0 <= self.thermistor_min_v and self.thermistor_max_v <= self.adc_reference_v):
            raise ConfigError(f"{where}: [thermal] needs 0 <= thermistor_min_v and "
                              f"thermistor_max_v <= adc_reference_v (the ADC's input range)")
        if self.adc_bits > 24:
            raise ConfigError(f"{where}: [thermal] adc_bits must be at most 24, "
                              f"got {self.adc_bits}")
        rules = [
            (self.max_substep_s >= MIN_SUBSTEP_S, f"max_substep_s >= {MIN_SUBSTEP_S:g}"),
            (self.solidus_c < self.melting_point_c, "solidus_c < melting_point_c"),
            (self.thermistor_min_c < self.ambient_c < self.solidus_c,
             "thermistor_min_c < ambient_c < solidus_c"),
            (self.thermistor_min_c < self.rigid_setpoint_c
             and self.soft_setpoint_c < self.thermistor_max_c,
             "both set-points inside (thermistor_min_c, thermistor_max_c)"),
            (self.rod_diameter_m < self.tube_inner_diameter_m < self.tube_outer_diameter_m,
             "rod_diameter_m < tube_inner_diameter_m < tube_outer_diameter_m"),
            (self.wire_diameter_m < (self.tube_inner_diameter_m - self.rod_diameter_m) / 2.0,
             "wire_diameter_m < the metal layer's thickness (tube_inner - rod diameter) / 2"),
            (self.coil_resistance_ohm <= self.circuit_resistance_ohm,
             "coil_resistance_ohm <= circuit_resistance_ohm (the rest is leads and driver)"),
            (1.0 + self.coil_tempco_per_k * (self.thermistor_min_c - self.resistance_ref_c) > 0.0,
             "a positive coil resistance down to thermistor_min_c: 1 + coil_tempco_per_k * "
             "(thermistor_min_c - resistance_ref_c) > 0"),
        ]
        for ok, rule in rules:
            if not ok:
                raise ConfigError(f"{where}: [thermal] needs {rule}")
        rise_k = self.thermistor_max_c - self.resistance_ref_c
        hot_ohm = self.circuit_resistance_ohm + (
            self.coil_resistance_ohm * self.coil_tempco_per_k * rise_k)
        if self.supply_voltage_v < self.max_current_a * hot_ohm:
            raise ConfigError(
                f"{where}: [thermal] supply_voltage_v {self.supply_voltage_v:g} cannot drive "
                f"max_current_a {self.max_current_a:g} through the heater at thermistor_max_c "
                f"({hot_ohm:.2f} ohm): needs supply_voltage_v >= {self.max_current_a * hot_ohm:.2f}"
            )


@dataclass(frozen=True)
class SegmentNodes:
    """The true plant's segment split along its length (:mod:`twosr_mpc.model.thermal_nodes`).

    The controller's model (:mod:`twosr_mpc.model.thermal`) treats a segment as one lump; the
    nodal plant splits it into ``sections`` equal axial sections, each with the lump's three
    nodes scaled by ``1 / sections``, joined by axial conduction through the alloy, losing heat
    through their side to the room and, at the two end sections, into the plastic links.

    Attributes
    ----------
    sections : int
        Number of equal axial sections, from 1 to MAX_SECTIONS. One section with no end-link
        conductance, the side loss [thermal] metal_ambient_conductance_w_k and a full annulus is
        the lumped model.
    thermistor_section : int
        The section whose metal the thermistor sits in, 1-based (1 and ``sections`` are the
        ends), at most ``sections``.
    metal_conductivity_w_m_k : float
        Thermal conductivity of the alloy, for the axial conductance between neighbouring
        sections, ``k A / (l / n)`` with A the annulus between the rod and the tube.
    side_conductance_w_k : float
        The whole segment's loss through its side (tube surface) to the room; each section
        has ``1 / sections`` of it.
    end_link_conductance_w_k : float
        Conductance from each end section into the plastic link it joins (to the ambient), >= 0.
    alloy_fill_fraction : float
        Fraction of the annulus between the rod and the tube that the alloy fills, in (0, 1]
        (the coil's wire, the thermistor and voids take the rest): the plant's alloy mass, its
        sensible and latent heat, is this fraction of the lumped model's full annulus.
    """

    sections: int = _count()
    thermistor_section: int = _count()
    metal_conductivity_w_m_k: float = _positive()
    side_conductance_w_k: float = _positive()
    end_link_conductance_w_k: float = _rule("nonnegative")
    alloy_fill_fraction: float = _positive()

    def axial_conductance_w_k(self, thermal: Thermal, segment_length_m: float) -> float:
        """Conductance between two neighbouring sections' metal (W/K): ``k A n / l``, A the
        annulus between the rod and the tube times ``alloy_fill_fraction``.

        Parameters
        ----------
        thermal : Thermal
            The robot's ``[thermal]`` section (the rod and tube diameters).
        segment_length_m : float
            The segment's length (``geometry.segment_length_m``).

        Returns
        -------
        float
        """
        area_m2 = math.pi / 4.0 * (thermal.tube_inner_diameter_m ** 2 - thermal.rod_diameter_m ** 2)
        return (self.metal_conductivity_w_m_k * area_m2 * self.alloy_fill_fraction
                * self.sections / segment_length_m)

    def _check(self, where: str, thermal: Thermal, geometry: Geometry) -> None:
        if self.sections > MAX_SECTIONS:
            raise ConfigError(f"{where}: [segment_nodes] sections must be at most {MAX_SECTIONS}, "
                              f"got {self.sections}")
        if not self.alloy_fill_fraction <= 1.0:
            raise ConfigError(f"{where}: [segment_nodes] alloy_fill_fraction must be <= 1, "
                              f"got {self.alloy_fill_fraction:g}")
        if self.thermistor_section > self.sections:
            raise ConfigError(f"{where}: [segment_nodes] needs thermistor_section <= sections "
                              f"(1-based), got {self.thermistor_section} > {self.sections}")
        # the metal enthalpies are explicit (model/thermal_nodes.py): the substep must resolve a
        # section's fastest mode (Gershgorin: h sum(G) / C <= 1 keeps h lambda <= 2 with a
        # margin). Sensible heat capacity of one section: its alloy and tube, as
        # model.thermal_nodes.nodal_constants has it.
        n = self.sections
        length_m = geometry.segment_length_m
        th = thermal
        metal_m2 = math.pi / 4.0 * (th.tube_inner_diameter_m ** 2 - th.rod_diameter_m ** 2)
        tube_m2 = math.pi / 4.0 * (th.tube_outer_diameter_m ** 2 - th.tube_inner_diameter_m ** 2)
        c_section = length_m / n * (
            metal_m2 * self.alloy_fill_fraction * th.metal_density_kg_m3
            * th.metal_specific_heat_j_kg_k
            + tube_m2 * th.silicone_density_kg_m3 * th.silicone_specific_heat_j_kg_k)
        g_sum = (4.0 * self.axial_conductance_w_k(thermal, length_m)
                 + (thermal.coil_metal_conductance_w_k + self.side_conductance_w_k) / n
                 + 2.0 * self.end_link_conductance_w_k)
        ratio = thermal.max_substep_s * g_sum / c_section
        if not ratio <= 1.0:
            raise ConfigError(
                f"{where}: [segment_nodes] needs max_substep_s x (4 G_axial + (G_coil_metal + "
                f"side_conductance_w_k) / n + 2 end_link_conductance_w_k) / C_section <= 1 for the "
                f"explicit metal nodes, got {ratio:.3g}: fewer sections or a shorter max_substep_s")


@dataclass(frozen=True)
class Variation:
    """Ranges from which a true robot is sampled (:func:`twosr_mpc.config.variation.sample_robot`).

    Each relative spread ``x`` draws a factor uniformly from ``[1 - x, 1 + x]``. The table is
    optional in a robot file; without it the robot has :data:`DEFAULT_VARIATION`.

    Attributes
    ----------
    ambient_c : tuple of 2 floats
        Room temperature interval ``[low, high]`` (°C), inside (thermistor_min_c, solidus_c).
    coil_resistance_rel : float
        Spread of the coil's resistance (the circuit resistance changes by the same ohms).
    latent_heat_rel : float
        Spread of the alloy's latent heat per kg.
    room_loss_rel : float
        Spread of the loss to the room: the side and end-link conductances of [segment_nodes]
        and the lumped [thermal] metal_ambient_conductance_w_k, by one common factor.
    alloy_mass_rel : float
        Spread of the alloy's mass (its density: sensible and latent heat both scale).
    wheel_radius_rel : float
        Spread of the wheel radius.
    """

    ambient_c: tuple[float, float] = _rule("temperature_pair")
    coil_resistance_rel: float = _rule("nonnegative")
    latent_heat_rel: float = _rule("nonnegative")
    room_loss_rel: float = _rule("nonnegative")
    alloy_mass_rel: float = _rule("nonnegative")
    wheel_radius_rel: float = _rule("nonnegative")

    #: The relative spreads, in the order sample_robot draws them (after the ambient).
    SPREADS = ("coil_resistance_rel", "latent_heat_rel", "room_loss_rel", "alloy_mass_rel",
               "wheel_radius_rel")

    def _check(self, where: str, thermal: Thermal) -> None:
        low, high = self.ambient_c
        if not thermal.thermistor_min_c < low <= high < thermal.solidus_c:
            raise ConfigError(f"{where}: [variation] needs thermistor_min_c < ambient_c[0] <= "
                              f"ambient_c[1] < solidus_c, got [{low:g}, {high:g}]")
        for name in self.SPREADS:
            value = getattr(self, name)
            if not value < 1.0:
                raise ConfigError(f"{where}: [variation] {name} must be < 1, got {value:g}")
        # the hottest, most resistive coil of the range must still take max_current_a
        extra_ohm = thermal.coil_resistance_ohm * self.coil_resistance_rel
        coil_ohm = thermal.coil_resistance_ohm + extra_ohm
        rise_k = thermal.thermistor_max_c - thermal.resistance_ref_c
        hot_ohm = (thermal.circuit_resistance_ohm + extra_ohm
                   + coil_ohm * thermal.coil_tempco_per_k * rise_k)
        if thermal.supply_voltage_v < thermal.max_current_a * hot_ohm:
            raise ConfigError(
                f"{where}: [variation] coil_resistance_rel {self.coil_resistance_rel:g}: "
                f"supply_voltage_v {thermal.supply_voltage_v:g} cannot drive max_current_a "
                f"{thermal.max_current_a:g} through the most resistive coil at thermistor_max_c "
                f"({hot_ohm:.2f} ohm)")


#: The [variation] of a robot file without that table.
DEFAULT_VARIATION = Variation(ambient_c=(15.0, 35.0), coil_resistance_rel=0.15,
                              latent_heat_rel=0.20, room_loss_rel=0.30, alloy_mass_rel=0.15,
                              wheel_radius_rel=0.03)


@dataclass(frozen=True)
class Sensors:
    """The overhead camera that tracks the robot (:mod:`twosr_mpc.model.camera`; paper §V).

    The table is optional in a robot file; without it the robot has :data:`DEFAULT_SENSORS`.

    Attributes
    ----------
    camera_rate_hz : float
        Frames per second, captured at ``k / camera_rate_hz`` from the start of a task.
    camera_latency_s : float
        From a frame's capture to its arrival at the controller, >= 0.
    camera_drop_probability : float
        The chance that a frame never arrives, in [0, 1).
    marker_position_noise_m : float
        Standard deviation of each marker's measured position, per axis, >= 0.
    marker_angle_noise_rad : float
        Standard deviation of each marker's measured angle, >= 0.
    lu_marker_offset_m : float
        Where each LU's marker sits: this far outwards from its segment's end frame, along the
        frame's x axis, >= 0 (the LU's centre is end link + half a block).
    """

    camera_rate_hz: float = _positive()
    camera_latency_s: float = _rule("nonnegative")
    camera_drop_probability: float = _rule("nonnegative")
    marker_position_noise_m: float = _rule("nonnegative")
    marker_angle_noise_rad: float = _rule("nonnegative")
    lu_marker_offset_m: float = _rule("nonnegative")

    def _check(self, where: str) -> None:
        if not self.camera_drop_probability < 1.0:
            raise ConfigError(f"{where}: [sensors] camera_drop_probability must be < 1, got "
                              f"{self.camera_drop_probability:g}")


#: The [sensors] of a robot file without that table: the paper's camera, with the values of the
#: shipped prototype's file.
DEFAULT_SENSORS = Sensors(camera_rate_hz=30.0, camera_latency_s=0.066,
                          camera_drop_probability=0.02, marker_position_noise_m=0.001,
                          marker_angle_noise_rad=0.01, lu_marker_offset_m=0.053)


@dataclass(frozen=True)
class Tolerances:
    """Task-completion tolerances; they also weight the planners' error norm."""

    position_m: float = _positive()
    orientation_rad: float = _positive()
    curvature_per_m: float = _positive()


@dataclass(frozen=True)
class Spiral:
    """The paper's log-spiral fits (Table I) for spirals I, II, III."""

    a_over_l: tuple[float, float, float] = _rule("positive_triple")
    b_abs: tuple[float, float, float] = _rule("positive_triple")
    m: tuple[float, float, float] = _rule("positive_triple")
    abs_smoothing_rad: float = _positive()


@dataclass(frozen=True)
class KinematicsParams:
    """Settings of the exact constant-curvature model."""

    singular_lever_m2: float = _positive()


@dataclass(frozen=True)
class Robot:
    """All parameters of one 2SR agent. Frozen and hashable, so models can be cached per robot."""

    name: str = _rule("string")
    geometry: Geometry = _rule("section", cls=Geometry)
    motors: Motors = _rule("section", cls=Motors)
    thermal: Thermal = _rule("section", cls=Thermal)
    tolerances: Tolerances = _rule("section", cls=Tolerances)
    spiral: Spiral = _rule("section", cls=Spiral)
    kinematics: KinematicsParams = _rule("section", cls=KinematicsParams)
    segment_nodes: SegmentNodes = _rule("section", cls=SegmentNodes)
    #: optional in a file: DEFAULT_VARIATION when the table is absent
    variation: Variation = field(default=DEFAULT_VARIATION,
                                 metadata={"rule": "section", "cls": Variation, "optional": True})
    #: optional in a file: DEFAULT_SENSORS when the table is absent
    sensors: Sensors = field(default=DEFAULT_SENSORS,
                             metadata={"rule": "section", "cls": Sensors, "optional": True})

    @property
    def weights(self) -> tuple[float, float, float, float, float]:
        """Error-norm weights of (x, y, phi, kappa1, kappa2): one over each tolerance."""
        t = self.tolerances
        return (
            1.0 / t.position_m,
            1.0 / t.position_m,
            1.0 / t.orientation_rad,
            1.0 / t.curvature_per_m,
            1.0 / t.curvature_per_m,
        )


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _check_value(rule: str, value: Any, key: str) -> Any:
    if rule == "string":
        if not isinstance(value, str):
            raise ConfigError(f"{key} must be a string, got {type(value).__name__}")
        return value
    if rule in ("positive", "real", "temperature", "nonnegative"):
        return _check_real(rule, value, key)
    if rule == "count":
        if not isinstance(value, int) or isinstance(value, bool):
            raise ConfigError(f"{key} must be an integer, got {type(value).__name__}")
        if not 1 <= value <= MAX_COUNT:
            raise ConfigError(f"{key} must be from 1 to {MAX_COUNT}, got {short_repr(value)}")
        return value
    if rule == "temperature_pair":
        if not isinstance(value, list) or len(value) != 2:
            raise ConfigError(f"{key} must be a list of 2 temperatures [low, high]")
        low, high = (_check_real("temperature", v, f"{key}[{i}]") for i, v in enumerate(value))
        if not low <= high:
            raise ConfigError(f"{key} must be [low, high] with low <= high, "
                              f"got [{low:g}, {high:g}]")
        return (low, high)
    if rule == "positive_triple":
        if not isinstance(value, list) or len(value) != 3:
            raise ConfigError(f"{key} must be a list of 3 numbers")
        return tuple(_check_value("positive", v, f"{key}[{i}]") for i, v in enumerate(value))
    raise AssertionError(f"unknown rule {rule!r}")  # pragma: no cover - programming error


def _check_real(rule: str, value: Any, key: str) -> float:
    """A number of the rule "positive", "real" or "temperature" (see MAX_MAGNITUDE)."""
    if not _is_number(value):
        raise ConfigError(f"{key} must be a number, got {type(value).__name__}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{key} must be finite, got {value}")
    if abs(value) > MAX_MAGNITUDE:  # int or float: compared exactly, no overflow
        raise ConfigError(f"{key} must be at most {MAX_MAGNITUDE:g} in magnitude, "
                          f"got {short_repr(value)}")
    x = float(value)
    if rule == "nonnegative" and x < 0.0:
        raise ConfigError(f"{key} must be >= 0, got {x}")
    if rule == "positive" and x <= 0.0:
        raise ConfigError(f"{key} must be > 0, got {x}")
    if rule == "positive" and x < MIN_POSITIVE:
        raise ConfigError(f"{key} must be at least {MIN_POSITIVE:g}, got {x:g}")
    if rule == "temperature" and x <= ABSOLUTE_ZERO_C:
        raise ConfigError(f"{key} must be above absolute zero ({ABSOLUTE_ZERO_C:g} C), got {x:g}")
    return x


def _build(cls: type, table: Any, prefix: str) -> Any:
    where = f"[{prefix}]" if prefix else "top level"
    if not isinstance(table, dict):
        raise ConfigError(f"{where} must be a table")
    fields = dataclasses.fields(cls)
    names = {f.name for f in fields}
    unknown = sorted(set(table) - names)
    if unknown:
        raise ConfigError(f"unknown key {unknown[0]!r} in {where}")
    values = {}
    for f in fields:
        key = f"{prefix}.{f.name}" if prefix else f.name
        if f.name not in table:
            if f.metadata.get("optional"):
                values[f.name] = f.default
                continue
            kind = "section" if f.metadata["rule"] == "section" else "key"
            raise ConfigError(f"missing {kind} {key!r}")
        rule = f.metadata["rule"]
        if rule == "section":
            values[f.name] = _build(f.metadata["cls"], table[f.name], f.name)
        else:
            values[f.name] = _check_value(rule, table[f.name], key)
    return cls(**values)


def robot_from_dict(data: dict[str, Any], source: str = "robot") -> Robot:
    """Build and validate a :class:`Robot` from a parsed TOML table.

    Parameters
    ----------
    data : dict
        The parsed file.
    source : str
        Name used in error messages.

    Raises
    ------
    ConfigError
        With one line naming the key that is missing, of the wrong type or out of range.
    """
    try:
        robot = _build(Robot, data, "")
        robot.thermal._check(source)
        robot.segment_nodes._check(source, robot.thermal, robot.geometry)
        robot.variation._check(source, robot.thermal)
        robot.sensors._check(source)
    except ConfigError as exc:
        msg = str(exc)
        if not msg.startswith(source):
            msg = f"{source}: {msg}"
        raise ConfigError(msg) from None
    return robot


def robot_as_dict(robot: Robot) -> dict[str, Any]:
    """The tables of a robot file that :func:`robot_from_dict` turns back into ``robot``.

    Parameters
    ----------
    robot : Robot

    Returns
    -------
    dict
        One dict per section, tuples as lists; e.g. to validate a robot made with
        ``dataclasses.replace`` by rebuilding it.
    """
    def plain(value: Any) -> Any:
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
        if isinstance(value, tuple):
            return [plain(v) for v in value]
        return value

    out: dict[str, Any] = plain(robot)
    return out


def load_toml(path: str | Path, what: str = "file") -> dict[str, Any]:
    """Read a TOML file, turning every failure into a one-line :class:`ConfigError`."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise ConfigError(f"{what} {p}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"{what} {p}: is a directory") from None
    except OSError as exc:
        raise ConfigError(f"{what} {p}: cannot read ({exc.strerror})") from None
    except ValueError:  # a NUL character in the path
        raise ConfigError(f"{what} {str(path)!r}: not a valid path") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ConfigError(f"{what} {p}: larger than {MAX_FILE_BYTES} bytes")
    return parse_toml(raw, f"{what} {p.name}")


def parse_toml(raw: bytes, source: str) -> dict[str, Any]:
    """Parse TOML bytes; a decoding or syntax error becomes a one-line :class:`ConfigError`."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{source}: not UTF-8 text") from None
    try:
        return tomllib.loads(text)
    except (tomllib.TOMLDecodeError, ValueError) as exc:  # ValueError: an int of > 4300 digits
        first = str(exc).splitlines()[0] if str(exc) else "syntax error"
        raise ConfigError(f"{source}: invalid TOML ({first[:200]})") from None
    except RecursionError:
        raise ConfigError(f"{source}: invalid TOML (arrays or tables nested too deep)") from None


def load_robot(path: str | Path | None = None) -> Robot:
    """Load and validate a robot file; with no path, the paper's prototype.

    Parameters
    ----------
    path : str or Path, optional
        A robot TOML file. ``None`` loads the shipped ``models/prototype.toml``.

    Returns
    -------
    Robot
        Frozen, validated parameters.

    Raises
    ------
    ConfigError
        When the file cannot be read or parsed, or a key is missing, mistyped or out of range.
    """
    if path is None:
        raw = resources.files("twosr_mpc.config.data").joinpath(DEFAULT_ROBOT_FILE).read_bytes()
        return robot_from_dict(parse_toml(raw, f"robot file {DEFAULT_ROBOT_FILE}"),
                               f"robot file {DEFAULT_ROBOT_FILE}")
    data = load_toml(path, "robot file")
    return robot_from_dict(data, f"robot file {Path(path).name}")
