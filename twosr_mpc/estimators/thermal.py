"""The alloy's phase from the thermistors: an adaptive extended Kalman filter per segment.

Nothing on the robot measures how much of a segment's alloy is molten: its thermistor reads the
bead's temperature (:mod:`twosr_mpc.model.sensors`, ADC counts) and the board senses the heater
current. :class:`ThermalEKF` infers the melt fraction, with its uncertainty, from the two, and
adapts the model to the robot it runs on (the room temperature, the heater's power and the loss
to the room differ from the robot file's).

Filter (one per segment, independent; :mod:`twosr_mpc.model.thermal_sym` is its model)
-----------------------------------------------------------------------------------------

* Augmented state ``z = [H, T_c, T_r, T_s, T_a, p, g]``: metal enthalpy (J, zero at the solidus),
  coil, rod and bead temperatures (°C), and the parameters: room temperature (°C), heater power
  scale (``p R_c(T) I^2`` heats the coil) and loss scale (``g G_ma (T_m - T_a)`` goes to the
  room), the last three random walks. Input: the sensed heater current.
* Prediction: the CasADi model and its Jacobians, ``P = F P F^T + Q``, ``Q = diag(q) dt`` with
  ``q`` the options' spectral densities, plus the latent-heat inflation: while the predicted
  enthalpy moves through the mushy range [0, H_liq] the enthalpy gains the variance
  ``latent_sigma^2 H_liq |dH|`` (``dH`` the part of the step's change inside the range), so that
  crossing the whole range blind adds ``(latent_sigma H_liq)^2``: the latent heat and the
  alloy's mass are uncertain (±20 %, ±15 %), and on the melting plateau the power that goes in
  says little about the melt fraction. The kinks of the enthalpy -> temperature map are
  linearised statistically: the model is evaluated with the enthalpy's own standard deviation as
  its smoothing spread (``spread_j`` of :func:`~twosr_mpc.model.thermal_sym.thermal_sym`), i.e.
  it propagates ``E[T_m(H)]`` and ``E[T_m'(H)]``. Without this, a mean that strays a joule past a
  kink while ``sigma_H`` is several joules takes the far side's steep sensible slope for the
  truth, the reading then "pins" the enthalpy and the covariance collapses on the wrong side
  (that filter declared "rigid" up to 0.7 s before the truth in the tests).
* Measurement: the reading in counts, ``y = V(T_s) / LSB - 1/2`` (a count stands for the middle
  of its interval), linear in ``T_s``, with variance ``R = (thermistor_noise_v / LSB)^2 + 1/12``
  (noise and rounding) plus, with the probability ``P(0 < H < H_liq)`` that the metal is in the
  mushy range, ``(map_sigma_c dy/dT)^2``: the model's 1 K linear mushy range stands for a real
  eutectic plateau, whose temperature says little about how much has melted. On the plateau the
  enthalpy's uncertainty therefore grows rather than collapses; above the liquidus and below the
  solidus the map is the ordinary sensible one and the reading pins the enthalpy within a
  fraction of a joule.
* Update: Joseph form ``P = (I - K h) P (I - K h)^T + K R K^T``, symmetrised. Innovation gate:
  a reading whose normalised innovation ``|nu| / sqrt(S)`` exceeds ``gate_sigma`` is rejected and
  counted (a spike, a glitch); after ``max_rejections`` rejections in a row the model, not the
  sensor, is taken to be wrong: the covariance is scaled up so that the innovation sits on the
  gate, and the reading is used. A reading at or beyond either end of the thermistor range
  (an open or shorted thermistor) carries no information and is skipped (also counted).
* Start (:meth:`ThermalEKF.reset`): the first reading, taken at room temperature before any
  heating, gives the room temperature and every node's temperature (the reading's noise is
  common to all of them, plus ``initial_node_sigma_c`` of independent offset for each node and
  ``initial_ambient_sigma_c`` for the room), ``p = g = 1`` with ``initial_power_sigma`` and
  ``initial_loss_sigma``.

Observability: ``p`` shows in the rise rate while heating, ``g`` in the cooling rate and in the
steady hold's power (with ``T_a``), ``T_a`` in the first reading and in the cooling's asymptote.

Decision (:attr:`ThermalBelief.stiffness`, margin ``z``): ``"soft"`` only when the enthalpy's
lower confidence bound ``H - z sigma_H`` is at or above ``(1 - MELT_EPS) H_liq``, ``"rigid"`` only
when its upper bound ``H + z sigma_H`` is at or below ``MELT_EPS H_liq``, else
``"transitioning"``.

Cost: 66 us (median) an update of both segments on a loaded 2-core machine where
FibreThermal.step took 10 us (~45 us at its documented 7 us; ``benchmarks/thermal_ekf_speed.py``).
The 7 x 7 algebra of both segments is two CasADi SX Functions called through bound buffers
(~1 us of call overhead each, ~10 us of arithmetic): as numpy calls, each ~1.5-6 us, the same
products and the Joseph form took ~60 us more. numpy remains for the belief and the inputs.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from twosr_mpc.config.params import Robot
from twosr_mpc.errors import InputError, require_count, require_number, short_repr
from twosr_mpc.model.sensors import counts_voltage_v
from twosr_mpc.model.thermal import (
    MELT_EPS,
    FibreThermal,
    segment_constants,
    thermistor_temperature_c,
)
from twosr_mpc.model.thermal_sym import NP, NX, bind, substeps_for, thermal_sym

__all__ = ["ThermalEKFOptions", "ThermalBelief", "ThermalEKF", "STATE_NAMES", "POWER_SCALE_RANGE",
           "LOSS_SCALE_RANGE"]

STATE_NAMES = ("enthalpy_j", "coil_c", "rod_c", "sensor_c", "ambient_c", "power_scale",
               "loss_scale")
"""The augmented state of each segment's filter, in order."""

NZ = NX + NP
_H, _TC, _TR, _TS, _TA, _P, _G = range(NZ)
_HH, _TSTS, _TATA = _H * (NZ + 1), _TS * (NZ + 1), _TA * (NZ + 1)   # diagonal of a vec(P)

POWER_SCALE_RANGE = (0.2, 5.0)
"""The power scale's estimate is kept within this range (a wider error is a fault, not a
mismatch)."""

LOSS_SCALE_RANGE = (0.2, 5.0)
"""The loss scale's estimate is kept within this range."""


@dataclass(frozen=True)
class ThermalEKFOptions:
    """Settings of :class:`ThermalEKF`. Noise densities are per second (the step's process
    noise is the density times the step).

    Attributes
    ----------
    enthalpy_noise_j2_s : float
        Process noise of the metal enthalpy (J^2/s), >= 0.
    coil_noise_k2_s, rod_noise_k2_s, sensor_noise_k2_s : float
        Process noise of the coil, rod and bead temperatures (K^2/s), >= 0.
    ambient_noise_k2_s : float
        Random walk of the room temperature (K^2/s), >= 0.
    power_noise_1_s, loss_noise_1_s : float
        Random walks of the power and loss scales (1/s), >= 0.
    initial_ambient_sigma_c : float
        Uncertainty of the room temperature at the start beyond the first reading's noise (°C),
        > 0: the robot may not be quite at room temperature.
    initial_node_sigma_c : float
        Independent uncertainty of each node's temperature about the first reading (°C), > 0.
    initial_power_sigma, initial_loss_sigma : float
        Prior standard deviations of the power and loss scales about 1, > 0.
    latent_sigma : float
        Model-mismatch inflation of the phase change: relative uncertainty of the energy that
        melts the alloy (its latent heat and mass), >= 0 (see the module docstring).
    map_sigma_c : float
        Model-mismatch inflation of the reading in the mushy range: uncertainty of the metal's
        temperature there (°C), >= 0.
    z : float
        Decision margin in standard deviations, > 0.
    gate_sigma : float
        Innovation gate in standard deviations, > 0.
    max_rejections : int
        Rejections in a row after which the next reading is used with an inflated covariance,
        >= 1.
    """

    enthalpy_noise_j2_s: float = 1e-4
    coil_noise_k2_s: float = 1e-3
    rod_noise_k2_s: float = 1e-4
    sensor_noise_k2_s: float = 1e-4
    ambient_noise_k2_s: float = 1e-4
    power_noise_1_s: float = 1e-5
    loss_noise_1_s: float = 1e-5
    initial_ambient_sigma_c: float = 0.2
    initial_node_sigma_c: float = 0.05
    initial_power_sigma: float = 0.2
    initial_loss_sigma: float = 0.3
    latent_sigma: float = 0.15
    map_sigma_c: float = 0.1
    z: float = 3.0
    gate_sigma: float = 5.0
    max_rejections: int = 3

    def __post_init__(self) -> None:
        for name in ("enthalpy_noise_j2_s", "coil_noise_k2_s", "rod_noise_k2_s",
                     "sensor_noise_k2_s", "ambient_noise_k2_s", "power_noise_1_s",
                     "loss_noise_1_s", "latent_sigma", "map_sigma_c"):
            require_number(getattr(self, name), name, strict=False, maximum=1e6)
        for name in ("initial_ambient_sigma_c", "initial_node_sigma_c", "initial_power_sigma",
                     "initial_loss_sigma", "z", "gate_sigma"):
            require_number(getattr(self, name), name, maximum=1e6)
        require_count(self.max_rejections, "max_rejections", minimum=1)


@dataclass(frozen=True)
class ThermalBelief:
    """The filter's estimate of both segments after a reading (arrays of shape (2,)).

    Attributes
    ----------
    time_s : float
        Time since :meth:`ThermalEKF.reset` (the sum of the steps).
    melt_fraction, melt_sigma : numpy.ndarray
        Mean and standard deviation of the melt fraction ``clip(H / H_liq, 0, 1)`` under the
        Gaussian estimate of ``H``.
    temperature_c : numpy.ndarray
        Metal temperature at the mean enthalpy (°C).
    enthalpy_j, enthalpy_sigma_j : numpy.ndarray
        Mean and standard deviation of the metal enthalpy (J, zero at the solidus).
    sensor_c : numpy.ndarray
        The bead's estimated temperature (°C).
    ambient_c, ambient_sigma_c : numpy.ndarray
        The room temperature's estimate and its standard deviation (°C).
    power_scale, loss_scale : numpy.ndarray
        The heater power and loss scales' estimates.
    stiffness : tuple of str
        ``"soft"``, ``"rigid"`` or ``"transitioning"`` per segment, with the margin ``z``.
    rejected : numpy.ndarray of int
        Readings rejected by the gate or skipped as out of range since the reset.
    """

    time_s: float
    melt_fraction: np.ndarray
    melt_sigma: np.ndarray
    temperature_c: np.ndarray
    enthalpy_j: np.ndarray
    enthalpy_sigma_j: np.ndarray
    sensor_c: np.ndarray
    ambient_c: np.ndarray
    ambient_sigma_c: np.ndarray
    power_scale: np.ndarray
    loss_scale: np.ndarray
    stiffness: tuple[str, str]
    rejected: np.ndarray


def _phi(x: float) -> float:
    return math.exp(-0.5 * x * x) / math.sqrt(2.0 * math.pi)


def _cdf(x: float) -> float:
    return 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))


def _clipped_moments(mu: float, sigma: float, top: float) -> tuple[float, float]:
    """Mean and standard deviation of ``clip(X, 0, top)`` for ``X ~ N(mu, sigma^2)``."""
    if sigma <= 1e-12 * top:
        c = min(max(mu, 0.0), top)
        return c, 0.0
    al, be = -mu / sigma, (top - mu) / sigma
    c_a, c_b = _cdf(al), _cdf(be)
    pa, pb = _phi(al), _phi(be)
    inside = c_b - c_a
    m1 = top * (1.0 - c_b) + mu * inside + sigma * (pa - pb)
    m2 = top * top * (1.0 - c_b) + (mu * mu + sigma * sigma) * inside + sigma * (
        mu * pa - (top + mu) * pb)
    return m1, math.sqrt(max(m2 - m1 * m1, 0.0))


def _pair(value: Any, name: str) -> tuple[float, float]:
    """Two finite floats from an array_like of shape (2,) (a fast path for float arrays)."""
    if type(value) is np.ndarray and value.shape == (2,) and value.dtype == np.float64:
        a, b = float(value[0]), float(value[1])
        if math.isfinite(a) and math.isfinite(b):
            return a, b
    arr = _as_pair(value, name)
    return float(arr[0]), float(arr[1])


def _as_pair(value: Any, name: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be numbers, got {short_repr(value)}") from None
    if arr.shape != (2,):
        raise InputError(f"{name} must have shape (2,) (one per segment), got {arr.shape}")
    if not (math.isfinite(arr[0]) and math.isfinite(arr[1])):
        raise InputError(f"{name} must be finite, got {arr.tolist()}")
    return arr


@functools.lru_cache(maxsize=32)
def _ekf_functions(robot: Robot, n_substeps: int) -> tuple[ca.Function, ca.Function]:
    """The filter's algebra of both segments as two CasADi Functions (the 7 x 7 products cost
    a few microseconds in CasADi's virtual machine, ~60 us as numpy calls).

    ``predict(z (7, 2), P (49, 2), current_a (1, 2), dt_s, spread_j (1, 2), q (7, 2),
    latent_var_per_j) -> (z^- (7, 2), vec(P^-) (49, 2))`` with ``P^- = F P F^T + diag(q)`` plus
    ``latent_var_per_j |dH|`` on the enthalpy (``dH`` the predicted change inside [0, H_liq]).

    ``correct(z (7, 2), P (49, 2), gain (1, 2), r (1, 2), nu (1, 2)) -> (z^+, vec(P^+))``: the
    Joseph update with ``K = gain P h^T``, ``h = dy/dT_s e_TS``: ``z + K nu`` and
    ``(I - K h) P (I - K h)^T + K r K^T``, symmetrised (``gain = 0`` leaves a segment as it is).
    """
    sym = thermal_sym(robot, n_substeps)
    h_liq = segment_constants(robot).liquid_enthalpy_j
    b = _counts_per_k(robot)
    z2, p2 = ca.SX.sym("z", NZ, 2), ca.SX.sym("P", NZ * NZ, 2)
    cur2, dt, spread2 = ca.SX.sym("current_a", 1, 2), ca.SX.sym("dt_s"), ca.SX.sym("spread_j", 1, 2)
    q2, lat = ca.SX.sym("q", NZ, 2), ca.SX.sym("latent_var_per_j")
    gain2, r2, nu2 = ca.SX.sym("gain", 1, 2), ca.SX.sym("r", 1, 2), ca.SX.sym("nu", 1, 2)
    pred_cols, corr_cols = [], []
    hrow = ca.SX(1, NZ)
    hrow[_TS] = b
    for j in (0, 1):
        z, pm = z2[:, j], ca.reshape(p2[:, j], NZ, NZ)
        out = sym.linearised(z, cur2[j], dt, spread2[j])
        x_next = out[:NX]
        a_mat = ca.reshape(out[NX:NX + NX * NX], NX, NX)
        b_mat = ca.reshape(out[NX + NX * NX:], NX, NP)
        f_mat = ca.vertcat(ca.horzcat(a_mat, b_mat), ca.horzcat(ca.SX(NP, NX), ca.SX.eye(NP)))
        moved = ca.fabs(ca.fmin(ca.fmax(x_next[_H], 0.0), h_liq)
                        - ca.fmin(ca.fmax(z[_H], 0.0), h_liq))
        qd = q2[:, j] + ca.vertcat(lat * moved, ca.SX(NZ - 1, 1))
        p_next = ca.mtimes([f_mat, pm, f_mat.T]) + ca.diag(qd)
        pred_cols.append((ca.vertcat(x_next, z[NX:]), ca.vec(p_next)))
        k = pm[:, _TS] * gain2[j]
        a_jos = ca.SX.eye(NZ) - ca.mtimes(k, hrow)
        p_new = ca.mtimes([a_jos, pm, a_jos.T]) + r2[j] * ca.mtimes(k, k.T)
        p_new = 0.5 * (p_new + p_new.T)
        corr_cols.append((z + k * nu2[j], ca.vec(p_new)))
    opts = {"cse": True}
    predict = ca.Function("thermal_ekf_predict", [z2, p2, cur2, dt, spread2, q2, lat],
                          [ca.densify(ca.horzcat(*[c[i] for c in pred_cols])) for i in (0, 1)],
                          ["z", "P", "current_a", "dt_s", "spread_j", "q", "latent_var_per_j"],
                          ["z_pred", "P_pred"], opts)
    correct = ca.Function("thermal_ekf_correct", [z2, p2, gain2, r2, nu2],
                          [ca.densify(ca.horzcat(*[c[i] for c in corr_cols])) for i in (0, 1)],
                          ["z", "P", "gain", "r", "nu"], ["z_new", "P_new"], opts)
    return predict, correct


def _counts_per_k(robot: Robot) -> float:
    """Slope of the reading (ADC counts per kelvin at the bead) inside the thermistor range."""
    th = robot.thermal
    volts_per_k = (th.thermistor_max_v - th.thermistor_min_v) / (
        th.thermistor_max_c - th.thermistor_min_c)
    return volts_per_k / (th.adc_reference_v / (1 << th.adc_bits))


class ThermalEKF:
    """Extended Kalman filters of both segments' thermal state and parameters.

    Parameters
    ----------
    robot : Robot
        The controller's robot (the model), never the plant's.
    options : ThermalEKFOptions, optional

    Notes
    -----
    Call :meth:`reset` with the first reading before :meth:`update`. The two segments' filters
    are independent (each has its own room temperature estimate).
    """

    def __init__(self, robot: Robot, options: ThermalEKFOptions | None = None) -> None:
        if options is not None and not isinstance(options, ThermalEKFOptions):
            raise InputError(f"options must be ThermalEKFOptions, got {type(options).__name__}")
        self.robot = robot
        self.options = options or ThermalEKFOptions()
        th = robot.thermal
        k = segment_constants(robot)
        self._h_liq = k.liquid_enthalpy_j
        self._c_m = k.metal_heat_capacity_j_k
        full = 1 << th.adc_bits
        lsb_v = th.adc_reference_v / full
        self._top_count = float(full - 1)
        self._b = _counts_per_k(robot)                         # counts per K at the bead
        volts_per_k = self._b * lsb_v
        # a count c stands for the voltage (c + 1/2) LSB (twosr_mpc.model.sensors)
        self._c0 = (th.thermistor_min_v - th.thermistor_min_c * volts_per_k) / lsb_v - 0.5
        # readings at or beyond the counts that hold the range's ends are out of range
        self._lo_count = float(math.floor(th.thermistor_min_v / lsb_v))
        self._hi_count = float(math.floor(th.thermistor_max_v / lsb_v))
        self._r = (th.thermistor_noise_v / lsb_v) ** 2 + 1.0 / 12.0
        o = self.options
        self._r_map = (o.map_sigma_c * self._b) ** 2
        self._q_rate = np.array([o.enthalpy_noise_j2_s, o.coil_noise_k2_s, o.rod_noise_k2_s,
                                 o.sensor_noise_k2_s, o.ambient_noise_k2_s, o.power_noise_1_s,
                                 o.loss_noise_1_s])
        # buffers bound to the CasADi Functions: a (7, 2) or (49, 2) column-major matrix is a
        # (2, 7) or (2, 49) row-major array (one row per segment)
        self._z = np.zeros((2, NZ))            # the state
        self._p = np.zeros((2, NZ * NZ))       # its covariance (row j: segment j's, symmetric)
        self._cur = np.zeros(2)
        self._dt = np.zeros(1)
        self._spread = np.zeros(2)
        self._q = np.zeros((2, NZ))
        self._lat = np.array([o.latent_sigma ** 2 * self._h_liq])
        self._zp = np.zeros((2, NZ))           # the prediction
        self._pp = np.zeros((2, NZ * NZ))
        self._gain = np.zeros(2)
        self._reff = np.zeros(2)
        self._nu = np.zeros(2)
        self._calls: dict[int, tuple[Any, Any]] = {}
        self._dt_key: Any = None
        self._n = 1
        self._ready = False
        self._t = 0.0
        self._rejected = [0, 0]
        self._in_row = [0, 0]

    # ------------------------------------------------------------------ state

    @property
    def mean(self) -> np.ndarray:
        """The augmented state's estimate, shape (2, 7) (rows: segments; columns:
        :data:`STATE_NAMES`)."""
        return self._z.copy()

    @property
    def covariance(self) -> np.ndarray:
        """The augmented state's covariance, shape (2, 7, 7)."""
        return self._p.reshape(2, NZ, NZ).copy()

    def _counts_pair(self, counts: Any, name: str) -> tuple[float, float]:
        if type(counts) is np.ndarray and counts.shape == (2,) and counts.dtype.kind in "iu":
            a, b = float(counts[0]), float(counts[1])   # integer counts: finite
        else:
            a, b = _pair(counts, name)
        top = self._top_count
        if not (0.0 <= a <= top and 0.0 <= b <= top):
            raise InputError(f"{name} must be ADC counts within [0, {top:g}], got {[a, b]}")
        return a, b

    def reset(self, counts0: Any) -> ThermalBelief:
        """Start from the first reading of both thermistors, taken at room temperature before
        any heating.

        Parameters
        ----------
        counts0 : array_like, shape (2,)
            Each segment's thermistor reading (ADC counts).

        Returns
        -------
        ThermalBelief
            Both segments rigid (solid at the room temperature).

        Raises
        ------
        InputError
            For a reading of the wrong shape, not finite, outside the ADC's range, at an end
            of the thermistor range, or at or above the solidus (not room temperature).
        """
        y = np.array(self._counts_pair(counts0, "counts0"))
        th = self.robot.thermal
        if not (self._lo_count < y[0] < self._hi_count and self._lo_count < y[1] < self._hi_count):
            raise InputError(f"counts0 {y.tolist()} is at an end of the thermistor range: no "
                             f"room temperature can be read from it")
        t0 = thermistor_temperature_c(self.robot, counts_voltage_v(self.robot, y))
        if np.any(t0 >= th.solidus_c):
            raise InputError(f"counts0 reads {np.round(t0, 2).tolist()} C, not below the solidus "
                             f"{th.solidus_c:g} C: the first reading must be at room temperature")
        o = self.options
        z = self._z
        z[:, _H] = self._c_m * (t0 - th.solidus_c)
        z[:, _TC] = z[:, _TR] = z[:, _TS] = z[:, _TA] = t0
        z[:, _P] = 1.0
        z[:, _G] = 1.0
        # the reading's error is common to every temperature (all start at it)
        common = np.array([self._c_m, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0])
        own = np.array([self._c_m * o.initial_node_sigma_c, o.initial_node_sigma_c,
                        o.initial_node_sigma_c, o.initial_node_sigma_c, o.initial_ambient_sigma_c,
                        o.initial_power_sigma, o.initial_loss_sigma])
        p0 = np.outer(common, common) * (self._r / self._b ** 2) + np.diag(own ** 2)
        self._p[:] = p0.reshape(-1)
        self._ready = True
        self._t = 0.0
        self._rejected = [0, 0]
        self._in_row = [0, 0]
        return self._belief()

    # ------------------------------------------------------------------ filter

    def prepare(self, dt_s: float) -> None:
        """Build the filter's CasADi Functions for steps of ``dt_s`` now, rather than in the
        first :meth:`update` with that step (a control step must not build them)."""
        n = substeps_for(self.robot, dt_s)
        if n not in self._calls:
            predict, correct = _ekf_functions(self.robot, n)
            self._calls[n] = (
                bind(predict, [self._z, self._p, self._cur, self._dt, self._spread, self._q,
                               self._lat], [self._zp, self._pp]),
                bind(correct, [self._zp, self._pp, self._gain, self._reff, self._nu],
                     [self._z, self._p]))

    def _set_dt(self, dt_s: float) -> None:
        n = substeps_for(self.robot, dt_s)
        self.prepare(dt_s)
        self._n = n
        self._dt[0] = float(dt_s)
        self._q[:] = self._q_rate * float(dt_s)
        self._dt_key = (dt_s.__class__, dt_s)

    def update(self, dt_s: float, heater_current_a: Any, counts: Any) -> ThermalBelief:
        """Advance both filters by one step and take a reading.

        Parameters
        ----------
        dt_s : float
            Time since the last reading (s), > 0; split into FibreThermal's substeps.
        heater_current_a : array_like, shape (2,)
            The heater currents the board sensed over the step (A); held over it (the heat is
            ``R I^2``: over a step longer than the board's period, pass the RMS current).
        counts : array_like, shape (2,)
            Each thermistor's reading at the end of the step (ADC counts).

        Returns
        -------
        ThermalBelief

        Raises
        ------
        InputError
            Before :meth:`reset`, or for a step that is not a finite positive number, or inputs
            of the wrong shape, not finite, or counts outside the ADC's range.
        """
        if not self._ready:
            raise InputError("call reset(counts0) with the first reading before update")
        if (dt_s.__class__, dt_s) != self._dt_key:
            self._set_dt(dt_s)
        i0, i1 = _pair(heater_current_a, "heater_current_a")
        y0, y1 = self._counts_pair(counts, "counts")
        o = self.options
        hl, b = self._h_liq, self._b
        p = self._p
        cur, spread = self._cur, self._spread
        cur[0], cur[1] = i0, i1
        v0, v1 = float(p[0, _HH]), float(p[1, _HH])
        spread[0] = math.sqrt(v0) if v0 > 0.0 else 0.0
        spread[1] = math.sqrt(v1) if v1 > 0.0 else 0.0
        predict, correct = self._calls[self._n]
        predict()                                   # -> self._zp, self._pp
        zp, pp = self._zp, self._pp
        gain, reff, nus = self._gain, self._reff, self._nu
        for j, y in ((0, y0), (1, y1)):
            gain[j] = 0.0
            if not (self._lo_count < y < self._hi_count):
                self._rejected[j] += 1              # at an end of the range: no information
                continue
            mu, var = float(zp[j, _H]), float(pp[j, _HH])
            if var > 0.0:
                sd = math.sqrt(var)
                inside = _cdf((hl - mu) / sd) - _cdf(-mu / sd)
            else:
                inside = 1.0 if 0.0 < mu < hl else 0.0
            r = self._r + inside * self._r_map
            s = b * b * float(pp[j, _TSTS]) + r
            nu = y - (self._c0 + b * float(zp[j, _TS]))
            limit = o.gate_sigma * o.gate_sigma * s
            e2 = nu * nu
            if e2 > limit:
                self._in_row[j] += 1
                if self._in_row[j] <= o.max_rejections:
                    self._rejected[j] += 1
                    continue
                # the model, not the sensor, is off: widen the belief to reach the reading
                pp[j] *= e2 / limit
                s = b * b * float(pp[j, _TSTS]) + r
            self._in_row[j] = 0
            gain[j], reff[j], nus[j] = b / s, r, nu
        correct()                                   # -> self._z, self._p
        z = self._z
        for j in (0, 1):
            for i, (lo, hi) in ((_P, POWER_SCALE_RANGE), (_G, LOSS_SCALE_RANGE)):
                v = float(z[j, i])
                if not lo <= v <= hi:
                    z[j, i] = lo if v < lo else hi
        self._t += float(self._dt[0])
        return self._belief()

    # ------------------------------------------------------------------ outputs

    def _belief(self) -> ThermalBelief:
        z, p = self._z, self._p
        hl, c_m, zm = self._h_liq, self._c_m, self.options.z
        th = self.robot.thermal
        t_sol, dt_m = th.solidus_c, th.melting_point_c - th.solidus_c
        rows: list[tuple[float, ...]] = []
        st = ["", ""]
        for j in (0, 1):
            mu = float(z[j, _H])
            var = float(p[j, _HH])
            sd = math.sqrt(var) if var > 0.0 else 0.0
            m1, s1 = _clipped_moments(mu, sd, hl)
            f = min(max(mu / hl, 0.0), 1.0)
            st[j] = ("soft" if mu - zm * sd >= (1.0 - MELT_EPS) * hl else
                     "rigid" if mu + zm * sd <= MELT_EPS * hl else "transitioning")
            va = float(p[j, _TATA])
            rows.append((m1 / hl, s1 / hl, t_sol + dt_m * f + (mu - hl * f) / c_m, mu, sd,
                         float(z[j, _TS]), float(z[j, _TA]), math.sqrt(va) if va > 0.0 else 0.0,
                         float(z[j, _P]), float(z[j, _G])))
        v = np.array(rows).T      # (10, 2): one array, the fields its rows
        return ThermalBelief(self._t, v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9],
                             (st[0], st[1]), np.array(self._rejected, dtype=np.int64))

    def adapted_robot(self, segment: int | None = None) -> Robot:
        """The robot with the estimated parameters: the room temperature, the coil resistance
        scaled by ``p`` (the leads' kept) and the loss conductance scaled by ``g``.

        Parameters
        ----------
        segment : {0, 1} or None
            Whose estimates; ``None`` averages the two segments'.

        Returns
        -------
        Robot

        Raises
        ------
        InputError
            Before :meth:`reset`, or for a segment other than 0, 1 or None.
        """
        if not self._ready:
            raise InputError("call reset(counts0) with the first reading first")
        rows = self._z[[0, 1]] if segment is None else self._z[[_check_segment(segment)]]
        t_a, p, g = (float(np.mean(rows[:, i])) for i in (_TA, _P, _G))
        th = self.robot.thermal
        lo, hi = th.thermistor_min_c, th.solidus_c
        t_a = min(max(t_a, lo + 1e-6), hi - 1e-6)
        coil = th.coil_resistance_ohm * p
        thermal = dataclasses.replace(
            th, ambient_c=t_a, coil_resistance_ohm=coil,
            circuit_resistance_ohm=th.circuit_resistance_ohm - th.coil_resistance_ohm + coil,
            metal_ambient_conductance_w_k=th.metal_ambient_conductance_w_k * g)
        return dataclasses.replace(self.robot, thermal=thermal)

    def predictor(self, segment: int | None = None) -> FibreThermal:
        """A thermal model of the adapted robot at the current estimate, for predicting the
        remaining melt and solidify times of the robot the filter runs on.

        Parameters
        ----------
        segment : {0, 1} or None
            Whose parameter estimates the model takes (:meth:`adapted_robot`); both segments'
            states are the estimates either way. Pass the segment to be predicted.

        Returns
        -------
        FibreThermal
            A new model (the caller's to step), its controller idle.

        Raises
        ------
        InputError
            Before :meth:`reset`, or for a segment other than 0, 1 or None.
        """
        robot = self.adapted_robot(segment)
        z = self._z
        return FibreThermal.from_state(robot, z[:, _H], z[:, _TC], z[:, _TR], z[:, _TS])


def _check_segment(segment: Any) -> int:
    if isinstance(segment, (bool, np.bool_)) or not isinstance(segment, (int, np.integer)) or (
            segment not in (0, 1)):
        raise InputError(f"segment must be 0 (VSS1), 1 (VSS2) or None, got {short_repr(segment)}")
    return int(segment)
