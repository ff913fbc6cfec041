"""Imperfection figures of a device from its reduced model at the drive frequency: tilt split
and axes, drive-tilt coupling, quadrature, cross-axis and zero-rate output (with the bias of the
drive-tilt damping coupling, :func:`damping_coupling_bias`, beside it in closed form).

numpy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..models.reductors import symmetric_modal_model
from ..physics.imperfect_device import CoupledMode, ImperfectDevice, identify_modes

__all__ = ["sense_metrics", "damping_coupling_bias", "CoupledAnalysis", "analyse"]


def sense_metrics(Z: np.ndarray, g: float, omega: np.ndarray) -> dict[str, np.ndarray]:
    """Quadrature and cross-axis figures from the complex dynamic matrix at the drive frequency.

    The drive is held at ``theta_1 = a e^{i omega t}``; the sense coordinates
    ``s = (theta_2, theta_3, x_1)`` respond to the rate ``Omega`` through the Coriolis terms of
    the ROM (``+g W3 theta1'`` in the theta_2 equation, ``-g W2 theta1'`` in theta_3) and to the
    drive through the coupling column ``Z_s1`` (quadrature). With ``r = Z_ss^-1 f``:

    * the theta_2 channel measures W3: direct response ``S = r(W3)``, cross response
      ``r(W2)``, quadrature ``r_q``;
    * the theta_3 channel measures W2: direct ``r(W2)``, cross ``r(W3)``.

    ``cross_axis`` is the in-phase (with the direct response) part of ``cross / direct``: the
    indicated rate per unit rate about the other in-plane axis [1]. ``quadrature_rate`` is
    ``Re(i r_q / S)``: the rate amplitude whose Coriolis torque equals the quadrature torque, in
    quadrature with it [rad/s] (``~ K_21 / (g omega)`` on theta_2, ``-K_31 / (g omega)`` on
    theta_3); ``zero_rate_output`` is ``Re(r_q / S)``, its in-phase leak [rad/s].

    Parameters
    ----------
    Z : ndarray, shape (..., 4, 4), complex
        ``K - omega^2 M + i omega C`` in ROM coordinates (theta_1, theta_2, theta_3, x_1).
    g : float
        Gyroscopic coupling [kg m^2].
    omega : array_like, shape (...)
        Drive circular frequency [rad/s].

    Returns
    -------
    dict
        Arrays of shape (..., 2) for the (theta_2, theta_3) channels: ``cross_axis``,
        ``quadrature_rate``, ``zero_rate_output``, and ``scale_factor`` [rad per rad/s per rad of
        drive] (the complex direct response).
    """
    Z = np.asarray(Z, dtype=complex)
    omega = np.asarray(omega, dtype=float)
    Zss = Z[..., 1:, 1:]
    Zs1 = Z[..., 1:, 0]
    iwg = 1j * omega * g
    zeros = np.zeros(Z.shape[:-2])
    f_w3 = np.stack([-iwg * np.ones_like(zeros), zeros, zeros], axis=-1)
    f_w2 = np.stack([zeros, iwg * np.ones_like(zeros), zeros], axis=-1)
    F = np.stack([f_w3, f_w2, -Zs1], axis=-1)  # (..., 3, 3): columns W3, W2, quadrature
    R = np.linalg.solve(Zss, F)
    r3, r2, rq = R[..., :, 0], R[..., :, 1], R[..., :, 2]
    direct = np.stack([r3[..., 0], r2[..., 1]], axis=-1)
    cross = np.stack([r2[..., 0], r3[..., 1]], axis=-1)
    quad = np.stack([rq[..., 0], rq[..., 1]], axis=-1)
    return {"cross_axis": np.real(cross / direct), "cross_axis_abs": np.abs(cross / direct),
            "quadrature_rate": np.real(1j * quad / direct),
            "zero_rate_output": np.real(quad / direct), "scale_factor": direct}


def damping_coupling_bias(damping: np.ndarray, g: float) -> tuple[float, float]:
    """Closed-form rate bias of the drive-tilt damping coupling, per channel [rad/s].

    The damping torque ``-C_k1 theta_1'`` on theta_k is in phase with the drive velocity, as
    the Coriolis torque of the rate that theta_k measures (``-g W3 theta_1'`` on theta_2,
    ``+g W2 theta_1'`` on theta_3): the theta_2 channel reads ``W3 = C_12 / g``, the theta_3
    channel ``W2 = -C_13 / g``, in open loop (the same transfer function carries bias and rate)
    and in force rebalance (the torque that nulls it reads the same) alike.

    Parameters
    ----------
    damping : ndarray, shape (4, 4)
        Damping matrix ``C`` in ROM coordinates [N m s/rad, N s/m].
    g : float
        Gyroscopic coupling [kg m^2].

    Returns
    -------
    tuple of 2 floats
        ``(C_12 / g, -C_13 / g)``: the theta_2 channel (``rate_3_est``) and the theta_3 channel
        (``rate_2_est``) [rad/s].

    >>> damping_coupling_bias(np.array([[1.0, 2.0, 3.0, 0], [2, 1, 0, 0], [3, 0, 1, 0],
    ...                                 [0, 0, 0, 1]]), 4.0)
    (0.5, -0.75)
    """
    C = np.asarray(damping, dtype=float)
    return float(C[0, 1] / g) + 0.0, float(-C[0, 2] / g) + 0.0  # no -0.0


@dataclass(frozen=True)
class CoupledAnalysis:
    """Coupled modes and imperfection figures of one device.

    Attributes
    ----------
    modes : list of CoupledMode
        The lowest natural modes.
    drive_hz, tilt_low_hz, tilt_high_hz, bounce_hz : float
        Frequencies of the identified modes [Hz].
    tilt_split_hz : float
        ``tilt_high_hz - tilt_low_hz`` [Hz].
    tilt_axis_deg : float
        Principal-axis angle of the tilt pair: the axis of the lower tilt mode in the
        theta2-theta3 plane, from E2 towards E3, in (-90, 90] [deg]; NaN when the pair is
        degenerate to numerical precision (split below 1e-9 of the tilt frequency).
    drive_tilt_coupling : tuple of float
        ``(K_12, K_13)``: off-diagonal entries theta1-theta2 and theta1-theta3 of the exact
        condensed dynamic stiffness at the drive frequency [N m/rad].
    quadrature_rate : tuple of float
        Equivalent quadrature rate of the theta_2 and theta_3 channels [rad/s]
        (:func:`sense_metrics`; ``~ (K_12 / (g w_D), -K_13 / (g w_D))``).
    cross_axis : tuple of float
        Cross-axis sensitivity of the theta_2 (W3-measuring) and theta_3 (W2-measuring) channels
        [1], from the reduced model at the drive frequency (:func:`sense_metrics`).
    zero_rate_output : tuple of float
        Zero-rate output in the Coriolis phase [rad/s]: the in-phase leak of the quadrature and
        the bias of the drive-tilt damping coupling (the drive force on the tilt's row of
        ``K - w^2 M + i w C``, both).
    damping_coupling_bias : tuple of float
        The damping coupling's part of it in closed form, ``(C_12 / g, -C_13 / g)`` [rad/s]
        (:func:`damping_coupling_bias`).
    g : float
        Gyroscopic coupling used [kg m^2].
    """

    modes: list[CoupledMode]
    drive_hz: float
    tilt_low_hz: float
    tilt_high_hz: float
    bounce_hz: float
    tilt_split_hz: float
    tilt_axis_deg: float
    drive_tilt_coupling: tuple[float, float]
    quadrature_rate: tuple[float, float]
    cross_axis: tuple[float, float]
    zero_rate_output: tuple[float, float]
    damping_coupling_bias: tuple[float, float]
    g: float

    def to_dict(self) -> dict:
        """JSON-ready dictionary (SI units; deg/s copies of the rates)."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "modes"}
        out = {k: (list(v) if isinstance(v, tuple) else v) for k, v in out.items()}
        out["quadrature_rate_deg_s"] = [math.degrees(v) for v in self.quadrature_rate]
        out["modes"] = [m.to_dict() for m in self.modes]
        return out


def analyse(device: ImperfectDevice, n_modes: int = 6) -> CoupledAnalysis:
    """Coupled modes, tilt split and axes, drive-tilt coupling, quadrature and cross-axis.

    Parameters
    ----------
    device : ImperfectDevice
        The device.
    n_modes : int
        Number of modes to compute (>= 4; the first six are the rotor's rigid-body modes).

    Returns
    -------
    CoupledAnalysis
    """
    if n_modes < 4:
        raise ValueError(f"n_modes must be at least 4 (drive, two tilt, bounce), got {n_modes!r}")
    modes = device.modes(n_modes)
    ids = identify_modes(modes)
    md, lo, hi, mb = (modes[ids[k]] for k in ("drive", "tilt_low", "tilt_high", "bounce"))
    split = hi.frequency_hz - lo.frequency_hz
    axis = lo.tilt_axis_deg if split > 1e-9 * lo.frequency_hz else float("nan")
    wD = md.omega
    Dc = device.condensed_dynamic_matrix(wD)
    nominal = symmetric_modal_model(device.design)
    Z = Dc + 1j * wD * nominal.damping_matrix
    sm = sense_metrics(Z, nominal.g, np.asarray(wD))
    pair = lambda a: (float(a[0]), float(a[1]))  # noqa: E731
    return CoupledAnalysis(
        modes=modes, drive_hz=md.frequency_hz, tilt_low_hz=lo.frequency_hz,
        tilt_high_hz=hi.frequency_hz, bounce_hz=mb.frequency_hz, tilt_split_hz=split,
        tilt_axis_deg=axis, drive_tilt_coupling=(float(Dc[0, 1]), float(Dc[0, 2])),
        quadrature_rate=pair(sm["quadrature_rate"]), cross_axis=pair(sm["cross_axis"]),
        zero_rate_output=pair(sm["zero_rate_output"]),
        damping_coupling_bias=damping_coupling_bias(nominal.damping_matrix, nominal.g),
        g=nominal.g)

