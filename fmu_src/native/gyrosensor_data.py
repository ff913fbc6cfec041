"""GyroSensor.fmu as a native FMU: the baseband sensor model's data for ``gyrosensor.c``.

The C model steps the linear baseband sensor of :func:`reduced_order.models.sensor.sensor_model`
exactly (:class:`~reduced_order.models.sensor.SensorStepper`'s maps), with the same run-time
parameters as the Python GyroSensor.fmu except the device's geometry, the tether deviations and
the two filter orders, which fix the model's structure and are designed here.

At build time this module writes the continuous-time model as an affine function of a small
coefficient vector ``p``: ``A(p) = sum_k p_k A_k`` (``p_0 = 1``), likewise ``B_u``, ``C`` and the
noise intensity ``W = B_w B_w^T`` (:data:`COEFFICIENTS`), one set per value of the structural
switch ``force_rebalance``. The C code computes ``p`` from the run-time parameters
(:func:`coefficients` is the same computation in Python): the carrier (the PLL's lock frequency,
a root the C finds with scipy's Brent method), the damping matrix entries from the quality
factors, the damping axis angle and the drive-tilt damping couplings, the loop gains, the
filter cut-offs, the calibrations and the noise intensities. The 1/f processes of the sense
readout, whose number depends on ``flicker_corner``, are appended by the C code
(:func:`assemble` does the same here).

With ``geometric_nonlinearity`` the mechanics are those at the operating point of the
run-time setpoint (:func:`~reduced_order.models.sensor.sensor_model` with the design's
stretching terms, :mod:`reduced_order.models.operating_point`): five more coefficients carry
the drive's relative stiffening ``(w_D(a) / w_D(0))^2 - 1``, the tilt's and the bounce's mean
stiffening (parts ``-M^-1 diag(K_ii)``) and their ``2 f_D`` depths (parts ``K_ii / 2`` coupling
each envelope with its conjugate); without the option they are 0. The terms (``GS_NL_*``) and
the Gauss-Legendre nodes of the orbit's quadratures are baked; the C computes the operating
point at initialisation (it depends on the terms and the amplitude only, not on the
temperature), and a calibration of 0 is the operating point's.

The die temperature T scales the device by similarity
(:func:`~reduced_order.models.temperature.device_at_temperature`: the modulus ratio ``e``, the
length ratio ``s``): every entry of the parts ``A_k, B_k, C_k, W_k`` is then its value at the
reference temperature times ``e^a s^b`` with small integer powers (a rotation's inertia goes as
``s^2``, its stiffness as ``e s^3``), which the build finds from the parts of the device scaled
by ``e = 2`` and by ``s = 2`` and bakes with each entry; the damping and the noise temperature
enter through the coefficients. The calibrations stay those of the reference temperature.

:func:`gyro_sensor_data` checks the decomposition before it writes it: at the build-time values
and at random run-time parameter points (die temperatures included), with and without force
rebalance, without and with ``geometric_nonlinearity`` (at the build-time setpoint, at 1 mrad and
at random setpoints), the assembled matrices equal those of ``sensor_model`` of the device at
that temperature to 1e-13 relative (:data:`AFFINE_TOLERANCE`), or it raises.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from reduced_order.constants import BOLTZMANN, SENSOR_GROWTH_LIMIT, SENSOR_TEMPERATURE_STEP
from reduced_order.models.flicker import FLICKER_BAND_HZ, flicker_gains, flicker_poles
from reduced_order.models.geometric_nonlinearity import (
    GeometricNonlinearity,
    geometric_nonlinearity,
)
from reduced_order.models.operating_point import _GL_W, _GL_X, operating_point
from reduced_order.models.reductors import (
    critical_damping,
    device_modal_model,
    drive_tilt_damping,
    symmetric_modal_model,
)
from reduced_order.models.sensor import (
    SENSE_CHANNELS,
    SensorElectronics,
    SensorNoise,
    baseband_matrices,
    sensor_model,
)
from reduced_order.models.temperature import device_at_temperature, modal_model_at_temperature
from reduced_order.physics.design import Design
from reduced_order.physics.imperfect_tethers import deviations_from_parameters
from reduced_order.physics.temperature import MaterialScaling, material_scaling
from reduced_order.signals import (
    DIE_TEMPERATURE,
    GYRO_SENSOR_NOISE_PARAMETERS,
    GYRO_SENSOR_PARAMETERS,
    TETHER_DEVIATIONS,
    names,
)

from .spec import NativeSpec

__all__ = ["GYRO_SENSOR", "COEFFICIENTS", "AFFINE_TOLERANCE", "RUN_TIME_DESIGN",
           "coefficients", "assemble", "affine_error", "gyro_sensor_data"]

TWO_PI = 2.0 * math.pi
#: the coefficients p_k of the affine model, in the order of gyrosensor.c's enum
COEFFICIENTS = (
    "one",          # 1
    "carrier",      # w [rad/s]: the baseband rotation
    "c_drive",      # damping matrix entries at the die temperature [N m s/rad, N s/m]
    "c_tilt_22", "c_tilt_23", "c_tilt_33", "c_bounce", "c_drive_tilt_2", "c_drive_tilt_3",
    "coriolis",     # a w [rad^2/s]: the nominal drive's Coriolis torques per rate
    "agc_kp", "agc_ki", "agc_kp_a", "agc_ki_a",   # the AGC PI and its setpoint terms
    "drive_lpf_w", "lpf_w",                       # 2 pi cut-off [rad/s]
    "fr_kp", "fr_ki",                             # rebalance PI
    "inv_sf",       # 1 / scale_factor [1/s]
    "fr_kp_k", "inv_k",                           # fr_kp / k, 1 / k (k the rebalance calibration)
    "kt_c_drive", "kt_c_tilt_22", "kt_c_tilt_23", "kt_c_tilt_33", "kt_c_bounce",  # k_B T c
    "kt_c_drive_tilt_2", "kt_c_drive_tilt_3",
    "readout_drive", "readout_sense",             # (pickoff^2 + lsb^2 h_adc / 6) (2 pi f_c)^2
    # geometric_nonlinearity (0 without): the operating point's relative stiffening
    "stiff_drive", "stiff_tilt", "stiff_bounce",  # (w_D(a) / w_D(0))^2 - 1, t_mean, b_mean
    "mod_tilt", "mod_bounce",                     # the 2 f_D depths t_2, b_2 (K_2 / K(0))
)
_K = {name: k for k, name in enumerate(COEFFICIENTS)}
#: the largest relative difference between the assembled matrices and sensor_model's
AFFINE_TOLERANCE = 1e-13
#: design parameters that stay run-time parameters of the native FMU: the damping and the
#: material over temperature
RUN_TIME_DESIGN = ("Q_drive", "Q_tilt", "Q_bounce", "Q_tilt_2", "Q_tilt_3", "damping_axis_angle",
                   "damping_coupling_2", "damping_coupling_3", "youngs_modulus_tc",
                   "thermal_expansion", "q_temperature_exponent", "reference_temperature")
#: the damping matrix entries of the coefficients c_drive ... c_drive_tilt_3
_DAMPING_ENTRIES = ((0, 0), (1, 1), (1, 2), (2, 2), (3, 3), (0, 1), (0, 2))
#: the scalings of the parts from which the powers of e and s of each entry are read
_UNIT_E, _UNIT_S = MaterialScaling(0.0, 2.0, 1.0, 1.0), MaterialScaling(0.0, 1.0, 2.0, 1.0)
_N_OUTPUTS = 7
_RANDOM_POINTS = 3  # per sense mode, besides the build-time values


# ------------------------------------------------------------------------------ the device
def _device(values: dict[str, Any]):
    """``(design, deviations, nominal, model)`` of the parameter values."""
    design = Design(**{p.name: float(values[p.name]) for p in Design.parameters()})
    deviations = deviations_from_parameters(
        design, {p.name: float(values.get(p.name, 0.0)) for p in TETHER_DEVIATIONS})
    return design, deviations, symmetric_modal_model(design), device_modal_model(design,
                                                                                  deviations)


def _damping_matrix(critical: np.ndarray, values: dict[str, Any]) -> np.ndarray:
    """The damping matrix at the reference temperature [N m s/rad, N s/m] (gyrosensor.c: the
    same operations as :func:`~reduced_order.models.reductors.tilt_damping`, then
    :func:`~reduced_order.models.reductors.drive_tilt_damping`, whose ValueError names the
    couplings of an indefinite matrix)."""
    q2 = float(values["Q_tilt_2"]) or float(values["Q_tilt"])
    q3 = float(values["Q_tilt_3"]) or float(values["Q_tilt"])
    angle = float(values["damping_axis_angle"])
    c, s = math.cos(angle), math.sin(angle)
    p2, p3 = critical[1] / q2, critical[1] / q3
    C = np.diag([critical[0] / float(values["Q_drive"]), 0.0, 0.0,
                 critical[3] / float(values["Q_bounce"])])
    C[1, 1], C[1, 2] = (c * p2) * c + (-s * p3) * (-s), (c * p2) * s + (-s * p3) * c
    C[2, 1], C[2, 2] = (s * p2) * c + (c * p3) * (-s), (s * p2) * s + (c * p3) * c
    return drive_tilt_damping(C, (float(values["damping_coupling_2"]),
                                  float(values["damping_coupling_3"])))


def _damping_entries(C: np.ndarray) -> tuple[float, ...]:
    """The entries of the coefficients c_drive ... c_drive_tilt_3 of a damping matrix."""
    return tuple(float(C[i, j]) for i, j in _DAMPING_ENTRIES)


def _scaling(design: Design, temperature: float) -> MaterialScaling:
    """The material's ratios of a die temperature (0: the reference temperature), as
    :func:`~reduced_order.models.temperature.device_at_temperature` applies them."""
    if float(temperature) == 0.0:
        return MaterialScaling(design.reference_temperature, 1.0, 1.0, 1.0)
    return material_scaling(design, temperature)


def _scaled_damping(C: np.ndarray, sc: MaterialScaling) -> np.ndarray:
    """The damping matrix at the scaling (modal_model_at_temperature's operations)."""
    d = np.array([sc.length_ratio] * 3 + [1.0])
    return C * (sc.frequency_ratio / sc.quality_ratio) * np.outer(d, d)


def _value(values: dict[str, Any], name: str) -> float:
    """A parameter's value, or its signal default when ``values`` lacks it."""
    if name in values:
        return float(values[name])
    signal = {s.name: s for s in GYRO_SENSOR_PARAMETERS + GYRO_SENSOR_NOISE_PARAMETERS}[name]
    return float(signal.default or 0.0)


def _option(values: dict[str, Any]) -> bool:
    """The parameter ``geometric_nonlinearity`` of the values (default false)."""
    return bool(values.get("geometric_nonlinearity", 0))


def coefficients(values: dict[str, Any], critical: np.ndarray, nominal, carrier: float,
                 h_adc: float, temperature: float,
                 terms: GeometricNonlinearity | None = None) -> np.ndarray:
    """The coefficient vector ``p`` (:data:`COEFFICIENTS`) of the run-time parameter values, as
    gyrosensor.c computes it.

    Parameters
    ----------
    values : dict
        Parameter values by name (SI).
    critical : ndarray
        ``omega_i M_i`` of the modes (:func:`~reduced_order.models.reductors.critical_damping`).
    nominal : ModalModel
        The nominal device at the reference temperature (its calibration).
    carrier : float
        The lock frequency [rad/s].
    h_adc : float
        The ADC's sample interval [s].
    temperature : float
        The die temperature of the model [K] (0: no Brownian forces, the material at the
        reference temperature).
    terms : GeometricNonlinearity, optional
        The design's stretching terms, used when ``geometric_nonlinearity`` is true: the
        operating point's stiffening and modulation, and its calibration for a calibration
        of 0.
    """
    p = np.zeros(len(COEFFICIENTS))
    a = _value(values, "drive_amplitude_setpoint")
    design = Design(**{f.name: float(values[f.name]) for f in Design.parameters()})
    reference = _damping_matrix(critical, values)
    cd = _damping_entries(_scaled_damping(reference, _scaling(design, temperature)))
    p[_K["one"]] = 1.0
    p[_K["carrier"]] = carrier
    for k, c in enumerate(cd):
        p[_K["c_drive"] + k] = c
    p[_K["coriolis"]] = a * carrier
    kp, ki = _value(values, "agc_kp"), _value(values, "agc_ki")
    p[_K["agc_kp"]], p[_K["agc_ki"]] = kp, ki
    p[_K["agc_kp_a"]], p[_K["agc_ki_a"]] = kp * a, ki * a
    wd = TWO_PI * _value(values, "drive_lpf_cutoff")
    ws = TWO_PI * _value(values, "lpf_cutoff")
    p[_K["drive_lpf_w"]], p[_K["lpf_w"]] = wd, ws
    fr_kp = _value(values, "fr_kp")
    p[_K["fr_kp"]], p[_K["fr_ki"]] = fr_kp, _value(values, "fr_ki")
    if _option(values):
        point = operating_point(nominal, terms, a)  # its terms part: no temperature
        p[_K["stiff_drive"]] = point.drive_frequency_ratio ** 2 - 1.0
        p[_K["stiff_tilt"]], p[_K["stiff_bounce"]] = point.tilt_stiffening, point.bounce_stiffening
        p[_K["mod_tilt"]], p[_K["mod_bounce"]] = point.modulation()[2:]
        sf0, k0 = _operating_calibration(nominal, a, float(reference[2, 2]),
                                         point.drive_frequency_ratio, point.tilt_stiffening,
                                         float(point.modulation()[2]))
    else:
        sf0, k0 = _calibration(nominal, a, float(reference[2, 2]))
    sf = _value(values, "scale_factor") or sf0
    k = _value(values, "rebalance_scale_factor") or k0
    p[_K["inv_sf"]] = 1.0 / sf
    p[_K["fr_kp_k"]], p[_K["inv_k"]] = fr_kp / k, 1.0 / k
    kt = BOLTZMANN * float(temperature)
    for j, c in enumerate(cd):
        p[_K["kt_c_drive"] + j] = kt * c
    pickoff, lsb = _value(values, "pickoff_noise"), _value(values, "adc_lsb")
    r2 = pickoff * pickoff + lsb * lsb * h_adc / 6.0
    p[_K["readout_drive"]], p[_K["readout_sense"]] = r2 * wd * wd, r2 * ws * ws
    return p


def _calibration(nominal, a: float, c33: float) -> tuple[float, float]:
    """:func:`~reduced_order.models.sensor.nominal_calibration` from the tilt damping ``c33``
    (gyrosensor.c: the same formula with real arithmetic)."""
    w = TWO_PI * float(nominal.natural_frequencies_hz[0])
    x = float(nominal.stiffness[2]) - float(nominal.mass[2]) * w * w
    y = w * c33
    k = float(nominal.g) * a * w
    return k * x / (x * x + y * y), k


def _operating_calibration(nominal, a: float, c33: float, ratio: float, t_mean: float,
                           t_2: float) -> tuple[float, float]:
    """:func:`~reduced_order.models.operating_point.operating_calibration` from the tilt damping
    ``c33`` and the operating point's drive frequency ratio, mean stiffening and modulation
    (gyrosensor.c: the same harmonic balance); NaN inside the parametric resonance."""
    w = TWO_PI * float(nominal.natural_frequencies_hz[0]) * ratio
    K, M = float(nominal.stiffness[2]), float(nominal.mass[2])
    k = float(nominal.g) * a * w
    dc = K * (1.0 + t_mean) - 0.5 * (K * t_2) - M * w * w
    ds = K * (1.0 + t_mean) + 0.5 * (K * t_2) - M * w * w
    det = dc * ds + (c33 * w) * (c33 * w)
    return (k * ds / det if det > 0.0 else math.nan), k


# ------------------------------------------------------------------------ affine parts
class _Layout(dict):
    """Slices of the core states (all but the 1/f processes) of one sense mode."""

    def __init__(self, nd: int, ns: int, fr: bool) -> None:
        super().__init__()
        self["mech"] = slice(0, 16)
        self["dlpf"] = slice(16, 16 + nd)
        self["agc"] = 16 + nd
        start = 17 + nd
        self["slpf"] = [slice(start + c * ns, start + (c + 1) * ns) for c in range(4)]
        start += 4 * ns
        self["frs"] = list(range(start, start + 4)) if fr else []
        self.nc = start + (4 if fr else 0)  # dynamic core states
        self.n0 = self.nc + 2                 # with the delta angles
        self["angles"] = slice(self.nc, self.n0)


def _unit_butterworth(order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`~reduced_order.models.electronics.butterworth_ss` at ``w = 1``: the filter of
    cut-off ``w`` is ``(w A, w B, C)`` (each entry of the original is ``w`` times one of
    these, the same product)."""
    n = int(order)
    A, B, C = np.zeros((n, n)), np.zeros(n), np.zeros(n)
    src, i = None, 0
    if n % 2:
        A[0, 0], B[0] = -1.0, 1.0
        src, i = 0, 1
    for k in range(n // 2):
        zeta = math.sin(math.pi * (2 * k + 1) / (2 * n))
        a, b = i, i + 1
        A[a, b], A[b, a], A[b, b] = 1.0, -1.0, -2.0 * zeta
        if src is None:
            B[b] = 1.0
        else:
            A[b, src] += 1.0
        src, i = a, i + 2
    C[src] = 1.0
    return A, B, C


class _Parts:
    """The matrices ``A_k, B_k, C_k, W_k`` of one sense mode (dense, per coefficient)."""

    def __init__(self, model, nd: int, ns: int, fr: bool) -> None:
        lay = self.layout = _Layout(nd, ns, fr)
        n, K = lay.n0, len(COEFFICIENTS)
        self.A, self.B = np.zeros((K, n, n)), np.zeros((K, n, 4))
        self.C, self.W = np.zeros((K, _N_OUTPUTS, n)), np.zeros((K, n, n))
        self.bd, self.bs = _unit_butterworth(nd), _unit_butterworth(ns)
        self._mechanics(model)
        self._drive_loop()
        filtered = self._sense_filters()
        self._sense_outputs(filtered, fr)
        self._noise()

    def _mechanics(self, model) -> None:
        lay, mech = self.layout, self.layout["mech"]
        n = lay.n0
        Minv = np.linalg.inv(model.mass_matrix)
        Am = np.block([[np.zeros((4, 4)), np.eye(4)],
                       [-Minv @ model.stiffness_matrix, np.zeros((4, 4))]])
        Bm = np.vstack([np.zeros((4, 4)), Minv])
        Cq = np.hstack([np.eye(4), np.zeros((4, 4))])
        A0, Bb, Cb = baseband_matrices(Am, Bm, Cq, 0.0)
        self.A[_K["one"], mech, mech] = A0
        self.A[_K["carrier"], mech, mech] = baseband_matrices(np.zeros((8, 8)), Bm, Cq, 1.0)[0]
        for k, (i, j) in enumerate(_DAMPING_ENTRIES):
            E = np.zeros((4, 4))
            E[i, j] = E[j, i] = 1.0
            Ad = np.zeros((8, 8))
            Ad[4:, 4:] = -Minv @ E
            self.A[_K["c_drive"] + k, mech, mech] = baseband_matrices(Ad, Bm, Cq, 0.0)[0]
        self.force_in = {(j, c): np.pad(Bb[:, 2 * j + k], (0, n - 16))
                         for j in range(4) for k, c in enumerate("IQ")}
        self.channel = {(j, c): np.pad(Cb[2 * j + k], (0, n - 16))
                        for j in range(4) for k, c in enumerate("IQ")}
        # the operating point's mean stiffening per coordinate group: K_ii times the relative
        # stiffening of stiff_drive, stiff_tilt, stiff_bounce
        for name, group in (("stiff_drive", (0,)), ("stiff_tilt", (1, 2)),
                            ("stiff_bounce", (3,))):
            E = np.zeros((4, 4))
            for i in group:
                E[i, i] = model.stiffness_matrix[i, i]
            As = np.zeros((8, 8))
            As[4:, :4] = -Minv @ E
            self.A[_K[name], mech, mech] = baseband_matrices(As, Bm, Cq, 0.0)[0]
        # the 2 f_D modulation: f_I = K_2/2 q_I, f_Q = -K_2/2 q_Q per coordinate
        for name, group in (("mod_tilt", (1, 2)), ("mod_bounce", (3,))):
            for j in group:
                half = 0.5 * float(model.stiffness_matrix[j, j])
                for c, sign in (("I", 1.0), ("Q", -1.0)):
                    self.A[_K[name]] += (sign * half) * np.outer(self.force_in[(j, c)],
                                                                 self.channel[(j, c)])
        for r in range(3):  # Coriolis torques of the drive per rate, times a w
            W = np.zeros(3)
            W[r] = 1.0
            cor = -model.gyroscopic(W)[:, 0]
            for j in range(4):
                self.B[_K["coriolis"], :, r] += self.force_in[(j, "I")] * cor[j]

    def _drive_loop(self) -> None:
        lay = self.layout
        dlpf, agc, n = lay["dlpf"], lay["agc"], lay.n0
        Ad, Bd, Cd = self.bd
        self.A[_K["drive_lpf_w"], dlpf, dlpf] = Ad
        self.A[_K["drive_lpf_w"], dlpf, :] += np.outer(Bd, self.channel[(0, "Q")])
        amp = self.amp = np.zeros(n)
        amp[dlpf] = Cd
        f1 = self.force_in[(0, "I")]
        self.A[_K["agc_ki"], agc, :] = -amp
        self.B[_K["agc_ki_a"], agc, 3] = 1.0
        self.A[_K["agc_kp"]] += np.outer(f1, -amp)
        self.A[_K["one"], :, agc] += f1
        self.B[_K["agc_kp_a"], :, 3] += f1

    def _sense_filters(self) -> dict[str, np.ndarray]:
        lay, n = self.layout, self.layout.n0
        As, Bs, Cs = self.bs
        filtered = {}
        for sl, ch in zip(lay["slpf"], SENSE_CHANNELS):
            j, c = int(ch[6]) - 1, ch[-1]
            self.A[_K["lpf_w"], sl, sl] = As
            self.A[_K["lpf_w"], sl, :] += np.outer(Bs, self.channel[(j, c)])
            m = np.zeros(n)
            m[sl] = Cs
            filtered[ch] = m
        return filtered

    def _sense_outputs(self, filtered: dict[str, np.ndarray], fr: bool) -> None:
        lay, n = self.layout, self.layout.n0
        C = self.C
        sign = {"theta_3_I": (0, 1.0), "theta_2_I": (1, -1.0), "theta_3_Q": (2, 1.0),
                "theta_2_Q": (3, -1.0)}
        if not fr:
            for ch, (row, s) in sign.items():
                C[_K["inv_sf"], row] = s * filtered[ch]
        else:  # u = -(kp m + integrator): rate = -u / k (axis 3), u / k (axis 2)
            for idx, ch in zip(lay["frs"], SENSE_CHANNELS):
                j, c = int(ch[6]) - 1, ch[-1]
                e = np.zeros(n)
                e[idx] = 1.0
                self.A[_K["fr_ki"], idx, :] = filtered[ch]
                self.A[_K["fr_kp"]] += np.outer(self.force_in[(j, c)], -filtered[ch])
                self.A[_K["one"]] += np.outer(self.force_in[(j, c)], -e)
                row, s = sign[ch]
                C[_K["fr_kp_k"], row] = s * filtered[ch]
                C[_K["inv_k"], row] = s * e
        C[_K["one"], 4] = self.amp
        self.A[:, lay["angles"], :] = C[:, 0:2, :]
        C[_K["one"], 5:7, lay["angles"]] = np.eye(2)

    def _noise(self) -> None:
        lay = self.layout
        for k, (i, j) in enumerate(_DAMPING_ENTRIES):  # 4 k_B T C on each envelope component
            E = np.zeros((4, 4))
            E[i, j] = E[j, i] = 1.0
            for c in "IQ":
                F = np.column_stack([self.force_in[(m, c)] for m in range(4)])
                self.W[_K["kt_c_drive"] + k] += 4.0 * F @ E @ F.T
        Bd, Bs = self.bd[1], self.bs[1]
        self.W[_K["readout_drive"], lay["dlpf"], lay["dlpf"]] = np.outer(Bd, Bd)
        for sl in lay["slpf"]:
            self.W[_K["readout_sense"], sl, sl] = np.outer(Bs, Bs)


_STACKS = ("A", "B", "C", "W")


def _powers(model, nd: int, ns: int, fr: bool) -> _Parts:
    """The parts of ``model`` (the device at the reference temperature) with, in
    ``parts.powers[name]``, the integer powers ``(a, b)`` of ``e`` and ``s`` of every entry of
    each stack: the entry of the device at ``(e, s)`` is ``e^a s^b`` times it. Read from the
    parts of the device scaled by ``e = 2`` and by ``s = 2``; ValueError if an entry does not
    scale as a power of both (or its pattern changes)."""
    parts = _Parts(model, nd, ns, fr)
    scaled = [_Parts(modal_model_at_temperature(model, sc), nd, ns, fr)
              for sc in (_UNIT_E, _UNIT_S)]
    parts.powers = {}
    for name in _STACKS:
        ref = getattr(parts, name)
        nz = ref != 0.0
        powers = []
        for other in scaled:
            ratio = np.ones_like(ref)
            ratio[nz] = getattr(other, name)[nz] / ref[nz]
            power = np.rint(np.log2(ratio))
            if (np.any((getattr(other, name) != 0.0) != nz)
                    or not np.all(np.abs(ratio / np.exp2(power) - 1.0) <= 1e-12)):
                raise ValueError(f"an entry of the sensor model's {name} does not scale as a "
                                 "power of the material's ratios")
            powers.append(power.astype(int))
        parts.powers[name] = tuple(powers)
    return parts


def _scaled_stack(parts: _Parts, name: str, sc: MaterialScaling) -> np.ndarray:
    """A stack of ``parts`` at the scaling: each entry times ``e^a s^b``."""
    a, b = parts.powers[name]
    return getattr(parts, name) * (sc.modulus_ratio ** a * sc.length_ratio ** b)


# ----------------------------------------------------------------------------- assembly
def _flicker_poles(values: dict[str, Any], noisy: bool) -> np.ndarray:
    on = (noisy and _value(values, "flicker_corner") > 0.0
          and _value(values, "pickoff_noise") > 0.0)
    return flicker_poles(_value(values, "flicker_corner")) if on else np.zeros(0)


def assemble(parts: _Parts, p: np.ndarray, values: dict[str, Any], noisy: bool,
             scaling: MaterialScaling):
    """``(A, B_u, C, W)`` of the full model (the core, the 1/f processes before the delta
    angles) at the coefficients ``p`` and the material scaling of the die temperature, as
    gyrosensor.c assembles it."""
    lay = parts.layout
    nf = _flicker_poles(values, noisy)
    nc, n = lay.nc, lay.n0 + 4 * nf.size
    where = np.r_[np.arange(nc), np.arange(nc, lay.n0) + 4 * nf.size]  # core -> full
    A, B, C, W = np.zeros((n, n)), np.zeros((n, 4)), np.zeros((_N_OUTPUTS, n)), np.zeros((n, n))
    A[np.ix_(where, where)] = np.tensordot(p, _scaled_stack(parts, "A", scaling), 1)
    B[where] = np.tensordot(p, _scaled_stack(parts, "B", scaling), 1)
    C[:, where] = np.tensordot(p, _scaled_stack(parts, "C", scaling), 1)
    W[np.ix_(where, where)] = np.tensordot(p, _scaled_stack(parts, "W", scaling), 1)
    if nf.size:
        b2 = flicker_gains(_value(values, "pickoff_noise"), _value(values, "flicker_corner"),
                           nf) ** 2
        bs = parts.bs[1]
        for c, sl in enumerate(lay["slpf"]):
            for k in range(nf.size):
                i = nc + c * nf.size + k
                A[i, i] = -nf[k]
                A[sl, i] = p[_K["lpf_w"]] * bs
                W[i, i] = b2[k]
    return A, B, C, W


# ------------------------------------------------------------------------ verification
def _python_sensor(values: dict[str, Any], noisy: bool, temperature: float,
                   terms: GeometricNonlinearity | None = None):
    """sensor_model of the Python GyroSensor.fmu at these values and die temperature [K] (with
    the stretching ``terms`` when ``geometric_nonlinearity`` is true), and its carrier."""
    design, _, nominal, model = _device(values)
    model = device_at_temperature(model, design, temperature)
    terms = terms if _option(values) else None
    electronics = SensorElectronics.from_parameters(
        {s.name: _value(values, s.name) for s in GYRO_SENSOR_PARAMETERS}, nominal, terms)
    noise = None
    if noisy:
        noise = SensorNoise(float(temperature), _value(values, "pickoff_noise"),
                            _value(values, "flicker_corner"), _value(values, "adc_lsb"),
                            nominal.communication_step())
    return sensor_model(model, electronics, noise, terms)


def _entrywise_error(a: np.ndarray, b: np.ndarray) -> float:
    """The largest relative difference of two matrices entry by entry (inf if their shapes or
    their patterns of nonzero entries differ)."""
    if a.shape != b.shape or np.any((a == 0.0) != (b == 0.0)):
        return math.inf
    nz = b != 0.0
    return float(np.max(np.abs(a[nz] - b[nz]) / np.abs(b[nz]))) if np.any(nz) else 0.0


def _check_point(parts: _Parts, values: dict[str, Any], critical: np.ndarray, nominal,
                 h_adc: float, terms: GeometricNonlinearity) -> float:
    """The largest relative error of the assembled model against sensor_model's at
    ``values`` (without and with noise); raise if it exceeds :data:`AFFINE_TOLERANCE`."""
    fr = bool(values["force_rebalance"])
    design = Design(**{f.name: float(values[f.name]) for f in Design.parameters()})
    temperature = float(values.get(DIE_TEMPERATURE.name, DIE_TEMPERATURE.default))
    worst = 0.0
    for noisy in (False, True):
        ref = _python_sensor(values, noisy, temperature, terms)
        p = coefficients(values, critical, nominal, ref.carrier, h_adc, temperature, terms)
        A, B, C, W = assemble(parts, p, values, noisy, _scaling(design, temperature))
        errors = {"A": _entrywise_error(A, ref.A), "B_u": _entrywise_error(B, ref.B_u),
                  "C": _entrywise_error(C, ref.C)}
        if noisy:
            errors["W"] = _entrywise_error(W, ref.B_w @ ref.B_w.T)
        bad = {k: e for k, e in errors.items() if not e <= AFFINE_TOLERANCE}
        if bad:
            raise ValueError(f"the affine sensor model differs from sensor_model "
                             f"(force_rebalance={fr}, noise={noisy}, geometric_nonlinearity="
                             f"{_option(values)}): relative errors {bad}")
        worst = max(worst, *errors.values())
    return worst


def _random_point(values: dict[str, Any], rng: np.random.Generator, fr: bool) -> dict:
    """Run-time parameters drawn around the build-time values (the structure kept)."""
    v = dict(values)
    loguniform = lambda lo, hi: float(math.exp(rng.uniform(math.log(lo), math.log(hi))))  # noqa: E731
    v.update(Q_drive=loguniform(100.0, 1e5), Q_tilt=loguniform(100.0, 1e5),
             Q_bounce=loguniform(10.0, 1e4),
             Q_tilt_2=loguniform(100.0, 1e5) if rng.random() < 0.7 else 0.0,
             Q_tilt_3=loguniform(100.0, 1e5) if rng.random() < 0.7 else 0.0,
             damping_axis_angle=float(rng.uniform(-1.5, 1.5)), force_rebalance=int(fr),
             pickoff_noise=loguniform(1e-13, 1e-9),
             damping_coupling_2=float(rng.uniform(-0.01, 0.01)),
             damping_coupling_3=float(rng.uniform(-0.01, 0.01)),
             q_temperature_exponent=float(rng.uniform(-2.0, 2.0)),
             youngs_modulus_tc=_value(values, "youngs_modulus_tc") * loguniform(0.5, 2.0),
             thermal_expansion=_value(values, "thermal_expansion") * loguniform(0.5, 2.0),
             **{DIE_TEMPERATURE.name: float(rng.uniform(200.0, 420.0))},
             flicker_corner=loguniform(0.01, 1e3), adc_lsb=loguniform(1e-9, 1e-5))
    for name in ("drive_amplitude_setpoint", "agc_kp", "agc_ki", "drive_lpf_cutoff",
                 "lpf_cutoff", "fr_ki"):
        v[name] = _value(values, name) * loguniform(0.5, 2.0)
    v["fr_kp"] = float(_value(values, "agc_kp") * rng.uniform(0.0, 1.0))
    if rng.random() < 0.5:
        v["scale_factor"] = float(rng.uniform(-2.0, 2.0))
        v["rebalance_scale_factor"] = float(rng.uniform(1e-12, 1e-9))
    return v


def _verify(parts: dict[bool, _Parts], values: dict[str, Any], critical: np.ndarray, nominal,
            h_adc: float, terms: GeometricNonlinearity | None) -> float:
    """Check the decomposition at the build-time values and at random points of both sense
    modes, without and with ``geometric_nonlinearity`` (at the build-time setpoint, at 1 mrad
    and at random setpoints and temperatures), and the damping from the design's quality
    factors exactly as the modal model forms it; return the largest relative error of the
    matrices."""
    rng = np.random.default_rng(20240611)
    option = np.random.default_rng(20240612)
    worst = 0.0
    rows, cols = zip(*_DAMPING_ENTRIES)
    for fr in (False, True):
        points = [dict(values, force_rebalance=int(fr))]
        points += [_random_point(values, rng, fr) for _ in range(_RANDOM_POINTS)]
        if terms is not None:  # an elastic rotor has none
            points += [dict(values, force_rebalance=int(fr), geometric_nonlinearity=1),
                       dict(values, force_rebalance=int(fr), geometric_nonlinearity=1,
                            drive_amplitude_setpoint=1e-3)]
            points += [dict(_random_point(values, option, fr), geometric_nonlinearity=1)
                       for _ in range(_RANDOM_POINTS)]
        for v in points:
            _, _, nom, model = _device(v)
            cd = _damping_entries(_damping_matrix(critical, v))
            want = np.array(model.damping_matrix)[list(rows), list(cols)]
            if not np.allclose(cd, want, rtol=1e-15, atol=0.0):
                raise ValueError("the damping matrix does not follow the quality factors "
                                 f"as baked ({cd} != {want})")
            worst = max(worst, _check_point(parts[fr], v, critical, nom, h_adc, terms))
    return worst


def affine_error(values: dict[str, Any]) -> float:
    """The largest relative error (entry by entry) of the affine model against
    ``sensor_model`` over the verification points of :func:`gyro_sensor_data` (it raises
    beyond :data:`AFFINE_TOLERANCE`).

    Parameters
    ----------
    values : dict
        Every parameter's build-time value by name (SI).
    """
    design, _, nominal, model = _device(values)
    nd, ns = int(values["drive_lpf_order"]), int(values["lpf_order"])
    parts = {fr: _powers(model, nd, ns, fr) for fr in (False, True)}
    return _verify(parts, values, critical_damping(design), nominal,
                   float(nominal.communication_step()),
                   None if design.elastic_rotor else geometric_nonlinearity(design))


# ----------------------------------------------------------------------------- the data
def _sparse(stack: np.ndarray, powers: tuple[np.ndarray, np.ndarray]) -> tuple[list[float], int]:
    """``[k, row, col, value, a, b, ...]`` of the nonzero entries of ``stack[k]`` (with the
    powers of e and s of each) and their count."""
    k, r, c = np.nonzero(stack)
    a, b = (p[k, r, c] for p in powers)
    out = np.column_stack([k, r, c, stack[k, r, c], a, b]).ravel()
    return [float(x) for x in out], int(k.size)


def _mode_data(prefix: str, parts: _Parts) -> dict[str, Any]:
    lay = parts.layout
    drive = np.zeros(lay.nc)
    drive[:lay["agc"] + 1] = 1.0  # mechanics, drive filter, AGC: the drive loop's states
    data: dict[str, Any] = {f"{prefix}NC": int(lay.nc), f"{prefix}DRIVE_LOOP": list(drive)}
    for name in _STACKS:
        entries, count = _sparse(getattr(parts, name), parts.powers[name])
        data[f"{prefix}{name}"] = entries
        data[f"{prefix}{name}_NNZ"] = count
    return data


def _kick_power(model, kick: np.ndarray) -> np.ndarray:
    """The power of ``s`` of each entry of the rate-step jump ``kick`` (8 x 3): ``-M^-1 b`` goes
    as ``s^2 / (d_i s)``; the modulus ratio does not enter. ValueError if an entry does not
    scale so."""
    unit = [2.0 * modal_model_at_temperature(model, sc).angular_acceleration_input()
            for sc in (_UNIT_E, _UNIT_S)]
    nz = kick != 0.0
    ratio = np.ones_like(kick)
    ratio[nz] = unit[1][nz] / kick[nz]
    power = np.rint(np.log2(ratio))
    if (np.any(unit[0] != kick) and not np.allclose(unit[0], kick, rtol=1e-14, atol=0.0)) \
            or not np.all(np.abs(ratio / np.exp2(power) - 1.0) <= 1e-12):
        raise ValueError("the rate-step jump does not scale as a power of the length ratio")
    return power


def _terms_data(terms: GeometricNonlinearity | None) -> dict[str, Any]:
    """The stretching terms' C constants ``GS_NL_*``; for none (an elastic rotor) a range of 0,
    which the C refuses with ``geometric_nonlinearity`` true, and one zero per fit."""
    fits = {"TORQUE": "torque_coefficients", "TILT": "tilt_coefficients",
            "BOUNCE": "bounce_coefficients"}
    data: dict[str, Any] = {"GS_NL_THETA_MAX": 0.0 if terms is None else float(terms.theta_max)}
    for key, name in fits.items():
        c = np.zeros(1) if terms is None else getattr(terms, name)
        data[f"GS_NL_N_{key}"] = int(c.size)
        data[f"GS_NL_{key}"] = [float(x) for x in c]
    return data


def gyro_sensor_data(values: dict[str, Any]) -> dict[str, Any]:
    """The C constants of the native GyroSensor.fmu (``GS_*``) from the build-time parameter
    values; raises ValueError if the affine decomposition does not reproduce sensor_model.

    Parameters
    ----------
    values : dict
        Every parameter's build-time value by name (SI): the design's fields, the tether
        deviations, the electronics and noise parameters.

    Returns
    -------
    dict
        Floats, ints and lists of floats (row-major arrays).
    """
    design, _, nominal, model = _device(values)
    nd, ns = int(values["drive_lpf_order"]), int(values["lpf_order"])
    critical = critical_damping(design)
    h_adc = float(nominal.communication_step())
    parts = {fr: _powers(model, nd, ns, fr) for fr in (False, True)}
    terms = None if design.elastic_rotor else geometric_nonlinearity(design)
    _verify(parts, values, critical, nominal, h_adc, terms)
    kick = 2.0 * model.angular_acceleration_input()
    kick_power = _kick_power(model, kick)
    sense = parts[False].layout["slpf"][0].start
    data: dict[str, Any] = {
        "GS_DRIVE_LPF_ORDER": nd, "GS_LPF_ORDER": ns, "GS_SENSE_LPF_START": int(sense),
        "GS_SENSE_B": [float(x) for x in parts[False].bs[1]],
        "GS_N_COEFFICIENTS": len(COEFFICIENTS),
        "GS_DEVICE_M": [float(x) for x in np.ravel(model.mass_matrix)],
        "GS_DEVICE_K": [float(x) for x in np.ravel(model.stiffness_matrix)],
        "GS_LOCK_W0": TWO_PI * float(model.natural_frequencies_hz[0]),
        "GS_CRITICAL": [float(x) for x in critical],
        "GS_CAL_W": TWO_PI * float(nominal.natural_frequencies_hz[0]),
        "GS_CAL_K33": float(nominal.stiffness[2]), "GS_CAL_M33": float(nominal.mass[2]),
        "GS_G": float(nominal.g), "GS_H_ADC": h_adc,
        "GS_KICK": [float(x) for x in np.ravel(kick)],
        "GS_KICK_S_POWER": [float(x) for x in np.ravel(kick_power)],
        "GS_TEMPERATURE_STEP": float(SENSOR_TEMPERATURE_STEP),
        "GS_GROWTH_LIMIT": float(SENSOR_GROWTH_LIMIT), "GS_BOLTZMANN": float(BOLTZMANN),
        "GS_FLICKER_LO_HZ": float(FLICKER_BAND_HZ[0]),
        "GS_FLICKER_HI_HZ": float(FLICKER_BAND_HZ[1]),
        # geometric_nonlinearity: the design's stretching terms and the orbit's quadrature
        **_terms_data(terms),
        "GS_GL_N": int(_GL_X.size),
        "GS_GL_X": [float(x) for x in _GL_X], "GS_GL_W": [float(x) for x in _GL_W],
    }
    data.update(_mode_data("GS_OL_", parts[False]))
    data.update(_mode_data("GS_FR_", parts[True]))
    return data


#: parameters fixed at build time: the geometry (the modal model), the tether deviations and
#: the two filter orders (the number of states)
_CONSTANT = frozenset(
    {p.name for p in Design.parameters() if p.name not in RUN_TIME_DESIGN}
    | set(names(TETHER_DEVIATIONS)) | {"drive_lpf_order", "lpf_order"})

GYRO_SENSOR = NativeSpec(
    name="GyroSensor",
    slave="fmu_src.gyro_sensor_slave:GyroSensor",
    sources=("gyrosensor.c",),
    constant_parameters=_CONSTANT,
    removed=frozenset(),
    data=gyro_sensor_data,
)
