"""python-control models of the gyroscope, with the signal names of MemsGyro.fmu.

* :func:`gyro_lti` — a :class:`control.StateSpace` for a constant rate vector: inputs
  ``torque_1, torque_2, torque_3, force_1, accel_1``; outputs = states
  ``theta_1, theta_2, theta_3, x_1, theta_1_dot, theta_2_dot, theta_3_dot, x_1_dot``.
* :func:`gyro_nonlinear` — a :class:`control.NonlinearIOSystem` with the rates
  ``rate_1, rate_2, rate_3`` as extra inputs (time-varying rates: the Coriolis terms are bilinear).

With ``angular_acceleration=True`` both take the die's angular acceleration
``rate_1_dot, rate_2_dot, rate_3_dot`` [rad/s2] as further inputs (the ``-b W'`` terms, input
matrix :meth:`~reduced_order.models.modal_model.ModalModel.angular_acceleration_input`).
A rate step ``dW`` is an impulse ``dW delta(t)`` of ``W'``: its response is ``dW`` times the
impulse response of ``rate_k_dot`` (:func:`control.impulse_response`), the exact counterpart of
the velocity jump of MemsGyro.fmu. The inputs are left out by default, so the systems keep the
interface above (a caller who varies the rates must supply their derivative to include the
term).

With ``geometric_nonlinearity`` :func:`gyro_nonlinear` adds the tethers' stretching
terms ``f_nl(q)`` of :mod:`reduced_order.models.geometric_nonlinearity`: the hardening drive
restoring torque (its free period is :func:`reduced_order.analysis.backbone.backbone`'s
``f_D(a)``) and the drive-induced tilt and bounce stiffening at the instantaneous ``theta_1``.

Both wire by name with :func:`control.interconnect`.
"""

from __future__ import annotations

from collections.abc import Sequence

import control
import numpy as np

from ..physics.design import Design
from ..signals import RATE_DERIVATIVES, names
from .geometric_nonlinearity import GeometricNonlinearity, geometric_nonlinearity
from .modal_model import INPUT_NAMES, RATE_NAMES, STATE_NAMES, ModalModel
from .reductors import symmetric_modal_model

__all__ = ["RATE_DOT_NAMES", "modal_model", "gyro_lti", "gyro_nonlinear"]

#: the angular-acceleration inputs ``rate_1_dot, rate_2_dot, rate_3_dot`` [rad/s2]
RATE_DOT_NAMES = names(RATE_DERIVATIVES)


def modal_model(design_or_model: Design | ModalModel) -> ModalModel:
    """Accept a :class:`Design` (analysed here) or a ready :class:`ModalModel`.

    Parameters
    ----------
    design_or_model : Design or ModalModel
        The device; a :class:`Design` is reduced with
        :func:`~reduced_order.models.reductors.symmetric_modal_model`.

    Returns
    -------
    ModalModel
        ``design_or_model`` itself if it is a :class:`ModalModel`.

    Raises
    ------
    TypeError
        If ``design_or_model`` is neither.
    """
    if isinstance(design_or_model, ModalModel):
        return design_or_model
    if isinstance(design_or_model, Design):
        return symmetric_modal_model(design_or_model)
    raise TypeError(f"expected a Design or ModalModel, got {type(design_or_model).__name__}")


def gyro_lti(design_or_model: Design | ModalModel, rates: Sequence[float] = (0.0, 0.0, 0.0),
             name: str = "gyro", angular_acceleration: bool = False) -> control.StateSpace:
    """Linear model of the four modes at the constant die rate ``rates`` [rad/s].

    Parameters
    ----------
    design_or_model : Design or ModalModel
        The device.
    rates : sequence of 3 floats
        Die angular rate (Omega1, Omega2, Omega3) about E1, E2, E3 [rad/s].
    name : str
        System name for :func:`control.interconnect`.
    angular_acceleration : bool
        Add the inputs ``rate_1_dot, rate_2_dot, rate_3_dot`` [rad/s2] (small angular
        accelerations about the constant ``rates``).

    Returns
    -------
    control.StateSpace
        8 states, 5 (8) inputs, 8 outputs (the states), named as in MemsGyro.fmu.
    """
    rates = np.asarray(rates, dtype=float)
    if rates.shape != (3,) or not np.all(np.isfinite(rates)):
        raise ValueError(f"rates must be three finite numbers [rad/s], got {rates!r}")
    model = modal_model(design_or_model)
    A, B = model.state_matrices(rates)
    inputs = list(INPUT_NAMES)
    if angular_acceleration:
        B = np.hstack((B, model.angular_acceleration_input()))
        inputs += list(RATE_DOT_NAMES)
    return control.ss(A, B, np.eye(8), np.zeros((8, B.shape[1])), inputs=inputs,
                      outputs=list(STATE_NAMES), states=list(STATE_NAMES), name=name)


def gyro_nonlinear(design_or_model: Design | ModalModel, name: str = "gyro",
                   angular_acceleration: bool = False,
                   geometric_nonlinearity: bool | GeometricNonlinearity = False
                   ) -> control.NonlinearIOSystem:
    """Model with the die rates as inputs (bilinear Coriolis terms).

    Inputs are ``rate_1, rate_2, rate_3`` [rad/s] followed by the five inputs of
    :func:`gyro_lti` (and, with ``angular_acceleration``, ``rate_1_dot, rate_2_dot, rate_3_dot``
    [rad/s2], which the caller keeps consistent with the rates); states and outputs as there.

    Parameters
    ----------
    design_or_model : Design or ModalModel
        The device.
    name : str
        System name for :func:`control.interconnect`.
    angular_acceleration : bool
        Add the angular-acceleration inputs (the ``-b W'`` terms).
    geometric_nonlinearity : bool or GeometricNonlinearity
        Add the tethers' geometric nonlinearity ``f_nl(q)`` (module docstring):
        ``True`` computes its coefficients from the :class:`Design` (about 15 ms); a
        :class:`~reduced_order.models.geometric_nonlinearity.GeometricNonlinearity` is used
        as given (needed with a :class:`ModalModel`).

    Returns
    -------
    control.NonlinearIOSystem
        8 states, 8 (11) inputs, 8 outputs (the states).

    Raises
    ------
    ValueError
        If ``geometric_nonlinearity=True`` comes with a :class:`ModalModel` (no design to
        compute the terms from).
    """
    model = modal_model(design_or_model)
    terms = _nonlinearity(design_or_model, geometric_nonlinearity)
    A0, B = model.state_matrices()
    inputs = list(RATE_NAMES + INPUT_NAMES)
    if angular_acceleration:
        B = np.hstack((B, model.angular_acceleration_input()))
        inputs += list(RATE_DOT_NAMES)
    Minv = np.linalg.inv(model.mass_matrix)
    stiffness = np.diag(model.stiffness_matrix).copy()

    def updfcn(t, x, u, params):
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        dx = A0 @ x + B @ u[3:]
        if terms is None:
            dx[4:] -= Minv @ (model.gyroscopic(u[:3]) @ x[4:])
        else:
            dx[4:] -= Minv @ (model.gyroscopic(u[:3]) @ x[4:] + terms.forces(x[:4], stiffness))
        return dx

    return control.nlsys(updfcn, lambda t, x, u, params: x, inputs=inputs,
                         outputs=list(STATE_NAMES), states=list(STATE_NAMES), name=name)


def _nonlinearity(design_or_model: Design | ModalModel,
                  option: bool | GeometricNonlinearity) -> GeometricNonlinearity | None:
    """The geometric-nonlinearity terms that ``option`` asks for (None: off)."""
    if isinstance(option, GeometricNonlinearity):
        return option
    if not isinstance(option, (bool, np.bool_)):
        raise TypeError("geometric_nonlinearity must be a bool or a GeometricNonlinearity, got "
                        f"{type(option).__name__}")
    if not option:
        return None
    if not isinstance(design_or_model, Design):
        raise ValueError("geometric_nonlinearity=True needs a Design (or pass the "
                         "GeometricNonlinearity of the device)")
    return geometric_nonlinearity(design_or_model)
