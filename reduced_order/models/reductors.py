"""Reductors: from the full-order device physics to the one reduced-order
:class:`~reduced_order.models.modal_model.ModalModel` (pyMOR's split of models and reductors).

* :func:`symmetric_modal_model` — the symmetric device: exact modal analysis, first modes
  normalised to unit rotor motion, g from the modal fields;
* :func:`imperfect_modal_model` — an imperfect device: the exact six-dof dynamic matrix condensed
  onto the ROM coordinates at the operating frequency (:func:`reduced_matrices`).

numpy and scipy only (vendored into MemsGyro.fmu).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..physics.coupling import gyroscopic_coefficients, inertial_participation
from ..physics.design import Design
from ..physics.elastic_modes import elastic_coupling, elastic_mode
from ..physics.imperfect_device import ImperfectDevice, analyse_frequencies
from ..physics.imperfect_tethers import ROM_COORDINATES, TetherDeviation
from ..physics.modes import ModalAnalysis, modal_analysis
from ..results import Result
from .modal_model import ModalModel

__all__ = ["symmetric_modal_model", "device_modal_model", "modal_model_from_analysis",
           "elastic_modal_model", "critical_damping",
           "tilt_damping", "drive_tilt_damping", "ReducedMatrices", "reduced_matrices",
           "condensation_frequencies", "linearised_mass_stiffness", "imperfect_modal_model"]


def modal_model_from_analysis(analysis: ModalAnalysis) -> ModalModel:
    """Reduce an exact modal analysis of the symmetric device to its :class:`ModalModel`.

    The first drive, tilt (twice) and bounce modes at unit rotor motion; damping
    ``C = diag(omega M / Q)`` from the design's quality factors, except for the tilt pair
    (:func:`tilt_damping`: anisodamping), with the drive-tilt damping coupling of
    :func:`drive_tilt_damping`; g and g23 from the modal fields
    (:func:`~reduced_order.physics.coupling.gyroscopic_coefficients`); ``m_B*`` is the rotor mass
    plus the tethers' ``int lambda U`` of the bounce shape; the inertial participations
    ``(b_D, b_T, b_T)`` from the modal fields
    (:func:`~reduced_order.physics.coupling.inertial_participation`).

    Parameters
    ----------
    analysis : ModalAnalysis
        Exact modal analysis of a design (:func:`~reduced_order.physics.modes.modal_analysis`).

    Returns
    -------
    ModalModel
    """
    d = analysis.design
    modes = [analysis.first(n) for n in ("drive", "tilt", "tilt", "bounce")]
    M = np.array([m.modal_mass for m in modes])
    w = np.array([m.omega for m in modes])
    c = gyroscopic_coefficients(analysis)
    lam = d.density * d.thickness * d.tether_width
    m_star = d.rotor_mass_properties.mass + 4.0 * lam * analysis.first("bounce").integrate(
        lambda s: s["U"])
    return _assemble(d, M, w, c.g, c.g23, c.g_rigid, float(m_star),
                     inertial_participation(analysis).values)


def _assemble(d: Design, M: np.ndarray, w: np.ndarray, g: float, g23: float, g_rigid: float,
              m_star: float, participation: tuple[float, float, float]) -> ModalModel:
    Q = np.array([d.Q_drive, d.Q_tilt, d.Q_tilt, d.Q_bounce])
    C = np.diag(w * M / Q)
    C[1:3, 1:3] = tilt_damping(w[1] * M[1], d.tilt_quality_factors, d.damping_axis_angle)
    C = drive_tilt_damping(C, (d.damping_coupling_2, d.damping_coupling_3))
    return ModalModel(mass_matrix=np.diag(M), damping_matrix=C,
                      stiffness_matrix=np.diag(w**2 * M), g=g, g23=g23, g_rigid=g_rigid,
                      bounce_participation=m_star, inertial_participation=participation)


def elastic_modal_model(design: Design, n_harmonics: int = 256, N: int = 32) -> ModalModel:
    """The :class:`ModalModel` of the symmetric device with the elastic (plate) rotor.

    The drive is the rigid rotor's (:func:`modal_model_from_analysis`: the plate is very stiff in
    its plane); the tilt pair and the bounce are the first elastic modes of
    :mod:`reduced_order.physics.elastic_modes` at unit rotor motion (the joint circle's rotation,
    the mean deflection at the joint), with their modal masses, g, g23, the tilt's inertial
    participation and ``m_B*`` from the plate's and tethers' fields; ``g_rigid`` stays the rigid
    rotor's ``J1 + J2 - J3``. Damping from the quality factors as for the rigid rotor.

    Parameters
    ----------
    design : Design
        The device, with an annular rotor (``rotor_model`` is not consulted).
    n_harmonics, N : int
        Circumferential harmonics per family and radial basis size of the plate model.

    Returns
    -------
    ModalModel
    """
    analysis = modal_analysis(design, n_modes=1)
    rigid = modal_model_from_analysis(analysis)
    tilt = elastic_mode(design, "tilt_e2", n_harmonics, N)
    bounce = elastic_mode(design, "bounce", n_harmonics, N)
    c = elastic_coupling(tilt, bounce, analysis)
    M = np.array([rigid.mass_matrix[0, 0], tilt.modal_mass, tilt.modal_mass, bounce.modal_mass])
    w = np.array([analysis.first("drive").omega, tilt.omega, tilt.omega, bounce.omega])
    b = rigid.inertial_participation
    return _assemble(design, M, w, c.g, c.g23, rigid.g_rigid, c.bounce_participation,
                     (b[0], c.inertial_tilt, c.inertial_tilt))


def tilt_damping(critical: float, quality_factors: tuple[float, float],
                 angle: float) -> np.ndarray:
    """The tilt pair's damping block with its own principal axes (anisodamping).

    ``C_T = R(angle) diag(omega_T M_T / Q_2, omega_T M_T / Q_3) R(angle)^T`` with ``R`` the
    rotation about E1 in the (theta_2, theta_3) plane; equivalently
    ``C_T = c_mean I + (dc / 2) [[cos 2 angle, sin 2 angle], [sin 2 angle, -cos 2 angle]]``,
    ``c_mean = (c_2 + c_3) / 2``, ``dc = c_2 - c_3``: the off-diagonal
    ``c_23 = (dc / 2) sin 2 angle`` couples the two sense axes through their velocities.
    ``Q_2 = Q_3`` gives ``c I`` for any angle (isotropic tilt damping).

    Parameters
    ----------
    critical : float
        ``omega_T M_T`` [N m s/rad].
    quality_factors : tuple of 2 floats
        ``(Q_2, Q_3)`` along the two damping axes [1]
        (:attr:`~reduced_order.physics.design.Design.tilt_quality_factors`).
    angle : float
        Angle about E1 from E2 to the first damping axis [rad].

    Returns
    -------
    ndarray, shape (2, 2)
        Symmetric positive-definite damping block [N m s/rad].

    >>> tilt_damping(1.0, (1.0, 0.5), math.pi / 4).round(12).tolist()
    [[1.5, -0.5], [-0.5, 1.5]]
    """
    c, s = math.cos(angle), math.sin(angle)
    R = np.array([[c, -s], [s, c]])
    Cp = np.diag([critical / quality_factors[0], critical / quality_factors[1]])
    return R @ Cp @ R.T


def drive_tilt_damping(damping: np.ndarray, couplings: tuple[float, float]) -> np.ndarray:
    """The damping matrix with the drive-tilt damping coupling.

    ``C_1k = C_k1 = kappa_k sqrt(C_11 C_kk)`` for the tilts k = 2, 3 (rows 1 and 2 of the ROM
    coordinates): a force on theta_k in phase with the drive velocity. At the drive motion
    ``theta_1 = a sin(phi)`` it is the torque ``C_1k a w cos(phi)``, in phase with the Coriolis
    torque ``g W a w cos(phi)`` of the rate that acts on theta_k (theta_2 carries ``-g W3``,
    theta_3 carries ``g W2``), so it reads as a rate bias ``C_1k / g`` on that axis, whatever
    the readout.

    Parameters
    ----------
    damping : ndarray, shape (4, 4)
        Symmetric damping matrix without the coupling [N m s/rad, N s/m].
    couplings : tuple of 2 floats
        ``(kappa_2, kappa_3)`` [1] (``damping_coupling_2``, ``damping_coupling_3``).

    Returns
    -------
    ndarray, shape (4, 4)
        The damping matrix (a new array; ``damping`` itself when both are 0).

    Raises
    ------
    ValueError
        If the couplings make the damping matrix indefinite (an active damper).

    >>> drive_tilt_damping(np.diag([4.0, 1.0, 1.0, 1.0]), (0.5, 0.0))[0].tolist()
    [4.0, 1.0, 0.0, 0.0]
    """
    if not any(couplings):
        return damping
    C = np.array(damping, dtype=float)
    for k, kappa in zip((1, 2), couplings):
        C[0, k] = C[k, 0] = kappa * math.sqrt(C[0, 0] * C[k, k])
    try:
        np.linalg.cholesky(C)
    except np.linalg.LinAlgError:
        raise ValueError(
            f"damping_coupling_2 = {couplings[0]:g} and damping_coupling_3 = {couplings[1]:g} "
            "make the damping matrix indefinite (an active damper) with this tilt damping"
        ) from None
    return C


@lru_cache(maxsize=64)
def symmetric_modal_model(design: Design) -> ModalModel:
    """The :class:`ModalModel` of the symmetric device: modal analysis (first modes only) and
    :func:`modal_model_from_analysis`, or :func:`elastic_modal_model` for ``rotor_model = 1``
    (cached per design; the model is immutable).

    Parameters
    ----------
    design : Design
        The device.

    Returns
    -------
    ModalModel

    >>> from reduced_order import preset
    >>> round(float(symmetric_modal_model(preset("paper")).angular_gain), 3)
    2.0
    """
    if design.elastic_rotor:
        return elastic_modal_model(design)
    return modal_model_from_analysis(modal_analysis(design, n_modes=1))


@dataclass(frozen=True, eq=False)
class ReducedMatrices(Result):
    """The reduced-order matrices of an imperfect device, in the ROM coordinates.

    Attributes
    ----------
    coordinates : tuple of str
        ``(theta_1, theta_2, theta_3, x_1)``.
    omega_ref : float
        Condensation frequency [rad/s].
    M, K : ndarray, shape (4, 4)
        Mass [kg m^2 ... kg] and stiffness [N m/rad ... N/m] matrices.
    C : ndarray, shape (4, 4)
        Damping of the nominal (symmetric) model, ``diag(omega_i M_i / Q_i)`` [N m s/rad ...].
    D_ref : ndarray, shape (4, 4)
        The exact condensed dynamic matrix at ``omega_ref``.
    g : float
        Gyroscopic coupling of the nominal model [kg m^2]: imperfections change it only at first
        order in the deviations (relative 1e-3 for a 1 % deviation).
    """

    coordinates: tuple[str, ...]
    omega_ref: float
    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    D_ref: np.ndarray
    g: float


def reduced_matrices(device: ImperfectDevice, omega_ref: float | None = None,
                     rel_step: float = 2e-3) -> ReducedMatrices:
    """Mass and stiffness matrices of the reduced-order model of an imperfect device.

    The exact dynamic matrix is condensed onto the ROM coordinates ``(theta_1, theta_2, theta_3,
    x_1)`` (unit rotor motion, as :class:`ModalModel`) at the reference frequency
    (the in-plane translations are eliminated exactly), then linearised in ``omega^2``:

        M = -d D_red / d omega^2 (omega_ref),   K = D_red(omega_ref) + omega_ref^2 M,

    so that ``K - omega^2 M`` equals the exact condensed dynamic matrix at ``omega_ref`` and agrees
    with it to first order around it. ``M`` is the rotor's inertia plus the tethers' kinetic
    energy of their exact shapes at ``omega_ref`` (for a symmetric device, the modal mass of
    :mod:`reduced_order.physics.modes` when ``omega_ref`` is the mode's frequency).

    Accuracy: the error of ``K - omega^2 M`` is second order in ``omega^2 - omega_ref^2``; with
    tethers much lighter than the rotor and all operating modes far below the first tether pole
    (~1.2 MHz) it is ~1e-6 relative on the bounce entries at 25 kHz for ``omega_ref`` at the drive
    frequency (``tests/test_imperfect.py`` measures the diagonal against ``ModalModel`` and the
    reduced model's frequencies against the exact coupled ones).

    Parameters
    ----------
    device : ImperfectDevice
        The device.
    omega_ref : float, optional
        Reference circular frequency [rad/s]; default: the device's drive frequency (the
        operating frequency, where quadrature and Coriolis forces act).
    rel_step : float
        Relative step in ``omega^2`` of the fourth-order central difference for ``M``.

    Returns
    -------
    ReducedMatrices
    """
    if omega_ref is None:
        omega_ref = analyse_frequencies(device)["drive"]
    Ds = [device.condensed_dynamic_matrix(w) for w in condensation_frequencies(omega_ref, rel_step)]
    M, K = linearised_mass_stiffness(Ds, omega_ref, rel_step)
    nominal = symmetric_modal_model(device.design)
    return ReducedMatrices(coordinates=ROM_COORDINATES, omega_ref=float(omega_ref), M=M, K=K,
                           C=nominal.damping_matrix, D_ref=Ds[2], g=nominal.g)


def critical_damping(design: Design) -> np.ndarray:
    """``omega_i M_i`` of the symmetric device's four coordinates (drive, the tilt pair, bounce;
    of the rigid or the elastic rotor) [N m s/rad, N s/m]: its damping at Q = 1, exactly as
    :func:`symmetric_modal_model` forms it (a quality factor ``Q_i`` divides it).

    Parameters
    ----------
    design : Design
        The device.

    Returns
    -------
    ndarray, shape (4,)
    """
    unit = design.replace(Q_drive=1.0, Q_tilt=1.0, Q_bounce=1.0, Q_tilt_2=0.0, Q_tilt_3=0.0,
                          damping_axis_angle=0.0, damping_coupling_2=0.0, damping_coupling_3=0.0)
    return np.diag(symmetric_modal_model(unit).damping_matrix).copy()


def condensation_frequencies(omega_ref: float, rel_step: float = 2e-3) -> list[float]:
    """The frequencies at which :func:`reduced_matrices` evaluates the condensed dynamic matrix
    [rad/s].

    ``sqrt(omega_ref^2 + k rel_step omega_ref^2)`` for ``k = -2 ... 2``.

    Parameters
    ----------
    omega_ref : float
        Reference circular frequency [rad/s], > 0.
    rel_step : float
        Relative step in ``omega^2``.
    """
    w2 = float(omega_ref) ** 2
    if not math.isfinite(w2) or w2 <= 0.0:
        raise ValueError(f"omega_ref must be a positive frequency, got {omega_ref!r}")
    h = rel_step * w2
    return [math.sqrt(w2 + k * h) for k in (-2, -1, 0, 1, 2)]


def linearised_mass_stiffness(dynamic: Sequence[np.ndarray], omega_ref: float,
                              rel_step: float = 2e-3) -> tuple[np.ndarray, np.ndarray]:
    """Mass and stiffness from the condensed dynamic matrices at the
    :func:`condensation_frequencies`.

    ``M = -dD/d omega^2`` (a fourth-order central difference) and
    ``K = D(omega_ref) + omega_ref^2 M``, both symmetrised.

    Parameters
    ----------
    dynamic : sequence of 5 ndarray, shape (4, 4)
        The condensed dynamic matrices at the five frequencies, in their order.
    omega_ref : float
        Reference circular frequency [rad/s].
    rel_step : float
        Relative step in ``omega^2``.
    """
    w2 = float(omega_ref) ** 2
    h = rel_step * w2
    D = dict(zip((-2, -1, 0, 1, 2), dynamic))
    dD = (D[-2] - 8.0 * D[-1] + 8.0 * D[1] - D[2]) / (12.0 * h)
    M = -0.5 * (dD + dD.T)
    K = D[0] + w2 * M
    return M, 0.5 * (K + K.T)


def imperfect_modal_model(device: ImperfectDevice, omega_ref: float | None = None) -> ModalModel:
    """The reduced-order :class:`~reduced_order.models.modal_model.ModalModel` of an imperfect
    device.

    The symmetric device gives :func:`symmetric_modal_model` unchanged (bit-exact). Otherwise
    the mass and stiffness are the full matrices of :func:`reduced_matrices` (their
    off-diagonal parts become ``mass_coupling`` / ``stiffness_coupling``: elastic drive-tilt
    coupling gives quadrature, tilt-tilt coupling turns the sense axes); damping, the gyroscopic
    couplings g, g23 and the bounce participation mass are those of the nominal design.

    Parameters
    ----------
    device : ImperfectDevice
        The device.
    omega_ref : float, optional
        Condensation frequency [rad/s]; default the device's drive frequency.

    Returns
    -------
    ModalModel
    """

    nominal = symmetric_modal_model(device.design)
    if all(d.is_zero() for d in device.deviations) and not np.any(device.extra_stiffness):
        return nominal
    red = reduced_matrices(device, omega_ref)
    return dataclasses.replace(nominal, mass_matrix=red.M, stiffness_matrix=red.K)


def device_modal_model(design: Design, deviations: Sequence[TetherDeviation]) -> ModalModel:
    """The modal model of a device given by its design and its four tethers' deviations: the
    symmetric device's (:func:`symmetric_modal_model`) when no tether deviates, else the
    imperfect device's (:func:`imperfect_modal_model`).

    Parameters
    ----------
    design : Design
        The nominal design.
    deviations : sequence of TetherDeviation
        One per tether (:mod:`reduced_order.physics.imperfect_tethers`).

    Returns
    -------
    ModalModel
    """
    if all(d.is_zero() for d in deviations):
        return symmetric_modal_model(design)
    return imperfect_modal_model(ImperfectDevice(design, tuple(deviations)))
