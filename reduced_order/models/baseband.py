"""Exact baseband (demodulated) models of carrier-modulated paths, for analysis and loop design.

An LTI system ``H(s) = C (sI - A)^-1 B + D`` driven by ``u(t) = u_I cos(w t) + u_Q sin(w t)`` has
the output ``y = Re(z e^{j w t})`` with the complex envelope ``z = H(s + j w) (u_I - j u_Q)``,
exactly (H has real coefficients). Synchronous demodulation
``y_I = LPF[2 y cos(w t)] = Re z`` and ``y_Q = LPF[2 y sin(w t)] = -Im z`` keeps this part and
removes the ``2 w`` terms. :func:`baseband_model` writes ``H(s + j w)`` as a real system of twice
the order: ``xr' = A xr + w xi + B u_I``, ``xi' = A xi - w xr - B u_Q``, ``y_I = C xr``,
``y_Q = -C xi``. Nothing is averaged, so the baseband model is as exact as the demodulator's
low-pass filter is ideal.

Drive phase convention (used throughout the electronics): ``theta_1 = a sin(phi)``, so the drive
velocity is ``a w cos(phi)``; the Coriolis torques ``g W2 theta_1_dot`` on theta_3 and
``-g W3 theta_1_dot`` on theta_2 are in the I (cosine) channel.
"""

from __future__ import annotations

import control
import numpy as np

from .modal_model import ModalModel
from .sensor import baseband_matrices
from .statespace import gyro_lti

__all__ = ["carrier_frequency", "baseband_model", "sense_baseband", "coriolis_response",
           "drive_baseband"]


def carrier_frequency(model: ModalModel, carrier: float | None = None) -> float:
    """The drive carrier [rad/s]: ``carrier``, or by default the drive natural frequency.

    Parameters
    ----------
    model : ModalModel
        The device's four-mode model.
    carrier : float, optional
        Circular frequency [rad/s].
    """
    return 2 * np.pi * model.natural_frequencies_hz[0] if carrier is None else float(carrier)


def baseband_model(sys: control.StateSpace, carrier: float, name: str | None = None
                   ) -> control.StateSpace:
    """Real baseband equivalent of ``sys`` for signals modulated on the carrier ``carrier``.

    Parameters
    ----------
    sys : control.StateSpace
        Continuous-time LTI system with named signals.
    carrier : float
        Carrier circular frequency w [rad/s].
    name : str, optional
        Name of the new system (default ``sys.name + "_bb"``).

    Returns
    -------
    control.StateSpace
        Inputs ``<u>_I, <u>_Q`` for each input u, outputs ``<y>_I, <y>_Q`` for each output y.
    """
    A, B, C, D = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))
    Ab, Bb, Cb = baseband_matrices(A, B, C, carrier)
    p, m = D.shape
    Db = np.zeros((2 * p, 2 * m))
    Db[0::2, 0::2] = D
    Db[1::2, 1::2] = D
    ch = lambda names: [f"{s}_{c}" for s in names for c in ("I", "Q")]  # noqa: E731
    return control.ss(Ab, Bb, Cb, Db, inputs=ch(sys.input_labels), outputs=ch(sys.output_labels),
                      states=[f"{s}_{c}" for c in ("re", "im") for s in sys.state_labels],
                      name=name or f"{sys.name}_bb")


def _tilt_lti(model: ModalModel) -> control.StateSpace:
    """The two tilt modes (torque_2, torque_3 -> theta_2, theta_3) at zero rate."""
    return control.ss(gyro_lti(model))[["theta_2", "theta_3"], ["torque_2", "torque_3"]]


def drive_baseband(model: ModalModel, carrier: float | None = None) -> control.StateSpace:
    """Baseband model of the drive mode: ``torque_1_I/Q -> theta_1_I/Q``.

    Parameters
    ----------
    model : ModalModel
        The device's four-mode model.
    carrier : float, optional
        Carrier circular frequency [rad/s] (default: the drive natural frequency).

    Returns
    -------
    control.StateSpace
        Inputs ``torque_1_I, torque_1_Q`` [N m]; outputs ``theta_1_I, theta_1_Q`` [rad].
    """
    w = carrier_frequency(model, carrier)
    drive = control.ss(gyro_lti(model))[["theta_1"], ["torque_1"]]
    return baseband_model(drive, w, name="drive_bb")


def sense_baseband(model: ModalModel, drive_amplitude: float, carrier: float | None = None,
                   with_torque: bool = False) -> control.StateSpace:
    """Baseband model of the open-loop sense path: rates -> demodulated tilt angles.

    The drive is held at ``theta_1 = a sin(w t)`` (``a = drive_amplitude`` [rad], ``w`` the
    carrier, default the drive natural frequency); the Coriolis torques are
    ``g a w W2 cos(w t)`` on theta_3 and ``-g a w W3 cos(w t)`` on theta_2.

    Parameters
    ----------
    model : ModalModel
        The device's four-mode model.
    drive_amplitude : float
        Drive amplitude a [rad].
    carrier : float, optional
        Drive circular frequency [rad/s] (default: the drive natural frequency).
    with_torque : bool
        Also expose the baseband rebalance torques ``torque_2_I, torque_2_Q, torque_3_I,
        torque_3_Q`` [N m] as inputs (force-rebalance design).

    Returns
    -------
    control.StateSpace
        Inputs ``rate_2, rate_3`` [rad/s] (and the torques); outputs ``theta_2_I, theta_2_Q,
        theta_3_I, theta_3_Q`` [rad].
    """
    w = carrier_frequency(model, carrier)
    bb = baseband_model(_tilt_lti(model), w, name="tilt_bb")
    k = model.coriolis_gain(drive_amplitude, w)  # Coriolis torque per rad/s [N m s]
    coriolis = control.ss([], [], [], [[0.0, -k], [0.0, 0.0], [k, 0.0], [0.0, 0.0]],
                          inputs=["rate_2", "rate_3"],
                          outputs=["cor_2_I", "cor_2_Q", "cor_3_I", "cor_3_Q"], name="coriolis")
    torque_in = ["torque_2_I", "torque_2_Q", "torque_3_I", "torque_3_Q"]
    sums = [control.summing_junction([f"cor_{a}_{c}", f"tq_{a}_{c}"], f"t_{a}_{c}", name=f"s{a}{c}")
            for a in (2, 3) for c in ("I", "Q")]
    ext = control.ss([], [], [], np.eye(4), inputs=torque_in,
                     outputs=[f"tq_{a}_{c}" for a in (2, 3) for c in ("I", "Q")], name="ext")
    tilt = bb.copy()
    tilt.set_inputs([f"t_{a}_{c}" for a in (2, 3) for c in ("I", "Q")])
    sys = control.ss(control.interconnect(
        [coriolis, ext, tilt, *sums], inputs=["rate_2", "rate_3"] + torque_in,
        outputs=["theta_2_I", "theta_2_Q", "theta_3_I", "theta_3_Q"], name="sense_bb"))
    return sys if with_torque else sys[:, ["rate_2", "rate_3"]]


def coriolis_response(model: ModalModel, drive_amplitude: float, carrier: float | None = None
                      ) -> complex:
    """Steady complex sense amplitude of theta_3 per rad/s of rate_2 [rad/(rad/s)].

    ``theta_3 = Re(S e^{j w t})`` with ``S = g a w H_T(j w)``: its in-phase part ``Re S`` is the
    mechanical scale factor seen by a demodulator locked to the drive velocity, ``|S|`` the
    sense amplitude. Equals ``(g / M_T) w a / (w_T^2 - w^2 + j w w_T / Q_T)`` (closed form).

    Parameters
    ----------
    model : ModalModel
        The device's four-mode model.
    drive_amplitude : float
        Drive amplitude a [rad].
    carrier : float, optional
        Drive circular frequency w [rad/s] (default: the drive natural frequency).

    Returns
    -------
    complex
        S [rad/(rad/s)].
    """
    w = carrier_frequency(model, carrier)
    H = 1.0 / (model.stiffness[2] - model.mass[2] * w**2 + 1j * w * model.damping[2])
    return complex(model.coriolis_gain(drive_amplitude, w) * H)
