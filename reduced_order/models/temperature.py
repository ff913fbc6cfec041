"""The reduced-order model at another temperature, by similarity.

The material model of :mod:`reduced_order.physics.temperature` scales every modulus by ``e``
and every length by ``s`` with the mass conserved, so the device at T is the device at T0
scaled by similarity, and its :class:`~reduced_order.models.modal_model.ModalModel` follows
without a new modal analysis. With ``p = (1, 1, 1, 0)`` the length powers of the coordinates
``(theta_1, theta_2, theta_3, x_1)`` and ``D = diag(s^p)``:

* ``M -> D M D`` (inertias ``m L^2``, the bounce mass unchanged);
* ``K -> e s D K D`` (a rotation's stiffness ``E L^3``, the bounce's ``E L``);
* ``C -> sqrt(e s) / (Q(T) / Q(T0)) D C D`` (``C = omega M / Q``: every frequency scales by
  ``sqrt(e s)``; the anisodamping's axes and the drive-tilt coupling keep their form);
* ``g``, ``g23``, ``g_rigid`` and the inertial participations by ``s^2``; the bounce
  participation mass is unchanged.

It is exact for the symmetric and the imperfect device alike (the tether deviations are lengths
and angles, scaled with the rest), and equals the modal analysis of
:func:`~reduced_order.physics.temperature.design_at_temperature` to rounding.

The terms of the geometric nonlinearity
(:class:`~reduced_order.models.geometric_nonlinearity.GeometricNonlinearity`) need no scaling:
they are relative to the model's own stiffnesses and functions of the drive angle, and the
stretching of a tether under a given angle is a ratio of lengths (the tension over the axial
stiffness), which the similarity keeps. The nominal design's terms at T0 are those of
:func:`~reduced_order.physics.temperature.design_at_temperature` at any T (the functions
``d(theta_1^2), t(theta_1), b(theta_1)`` agree to 1e-11).

:func:`device_at_temperature` is the rule of the FMUs' temperature parameters: a temperature of 0
stands for "no Brownian forces" and leaves the material at the reference temperature.

numpy only: vendored into the FMUs.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..physics.design import Design
from ..physics.temperature import MaterialScaling, material_scaling
from .modal_model import ModalModel

__all__ = ["modal_model_at_temperature", "device_at_temperature"]

#: the power of the length scale of each ROM coordinate's generalised mass (rad: 1, m: 0)
_LENGTH_POWER = np.array([1.0, 1.0, 1.0, 0.0])


def modal_model_at_temperature(model: ModalModel, scaling: MaterialScaling) -> ModalModel:
    """``model`` (at the reference temperature) at the temperature of ``scaling``.

    Parameters
    ----------
    model : ModalModel
        The device at its reference temperature.
    scaling : MaterialScaling
        The material's ratios (:func:`~reduced_order.physics.temperature.material_scaling`).

    Returns
    -------
    ModalModel
        ``model`` itself when ``scaling`` is the identity.
    """
    if scaling.is_identity:
        return model
    e, s, q = scaling.modulus_ratio, scaling.length_ratio, scaling.quality_ratio
    d = s ** _LENGTH_POWER
    DD = np.outer(d, d)
    b = (None if model.inertial_participation is None
         else np.asarray(model.inertial_participation, dtype=float) * s**2)
    return dataclasses.replace(
        model, mass_matrix=model.mass_matrix * DD,
        stiffness_matrix=model.stiffness_matrix * (e * s) * DD,
        damping_matrix=model.damping_matrix * (scaling.frequency_ratio / q) * DD,
        g=model.g * s**2, g23=model.g23 * s**2, g_rigid=model.g_rigid * s**2,
        inertial_participation=b)


def device_at_temperature(model: ModalModel, design: Design, temperature: float) -> ModalModel:
    """The device's model at the temperature of an FMU's temperature parameter or input.

    Parameters
    ----------
    model : ModalModel
        The device (symmetric or imperfect) at the design's reference temperature.
    design : Design
        Its nominal design (the material's temperature coefficients).
    temperature : float
        Temperature [K]; 0 (the switch "no Brownian forces") leaves the material at the
        reference temperature.

    Returns
    -------
    ModalModel
        ``model`` itself at the reference temperature and at 0.
    """
    if float(temperature) == 0.0:
        return model
    return modal_model_at_temperature(model, material_scaling(design, temperature))
