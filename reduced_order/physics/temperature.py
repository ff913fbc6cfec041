"""The device at another temperature: the material's temperature dependence.

About the design's ``reference_temperature`` T0 the material follows

* Young's modulus ``E(T) = E (1 + youngs_modulus_tc (T - T0))``, the shear modulus with it (the
  ratio ``e``);
* every length ``L (1 + thermal_expansion (T - T0))`` (the ratio ``s``), the mass conserved
  (the density scales by ``s^-3``);
* each quality factor ``Q (T0 / T)^q_temperature_exponent``.

Because ``e`` and ``s`` act on every modulus and every length alike, the device at T is the
device at T0 scaled by similarity: every natural frequency by ``sqrt(e s)``, the rotational
inertias and g by ``s^2``, the rotational stiffnesses by ``e s^3``
(:func:`reduced_order.models.temperature.modal_model_at_temperature` applies it to a model
without a new modal analysis). At T0 every ratio is exactly 1 and the design is unchanged.

Standard library only; vendored into the FMUs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .design import Design, RotorMassProperties

__all__ = ["MaterialScaling", "material_scaling", "design_at_temperature", "LENGTH_FIELDS",
           "MODULUS_FIELDS", "QUALITY_FIELDS"]

#: the design's lengths [m], the moduli [Pa] and the quality factors [1]
LENGTH_FIELDS = ("attach_radius", "tether_length", "thickness", "tether_width",
                 "rotor_outer_radius")
MODULUS_FIELDS = ("youngs_modulus", "shear_modulus")
QUALITY_FIELDS = ("Q_drive", "Q_tilt", "Q_bounce", "Q_tilt_2", "Q_tilt_3")


@dataclass(frozen=True)
class MaterialScaling:
    """The ratios of the material at one temperature to the material at the reference.

    Attributes
    ----------
    temperature : float
        The temperature T [K].
    modulus_ratio : float
        ``e = E(T) / E(T0)`` (and ``G(T) / G(T0)``) [1].
    length_ratio : float
        ``s = L(T) / L(T0)`` of every length [1].
    quality_ratio : float
        ``Q(T) / Q(T0)`` of every quality factor [1].
    """

    temperature: float
    modulus_ratio: float
    length_ratio: float
    quality_ratio: float

    @property
    def frequency_ratio(self) -> float:
        """``sqrt(e s)``: every natural frequency's ratio [1]."""
        return math.sqrt(self.modulus_ratio * self.length_ratio)

    @property
    def is_identity(self) -> bool:
        """True at the reference temperature (every ratio exactly 1)."""
        return self.modulus_ratio == self.length_ratio == self.quality_ratio == 1.0


def material_scaling(design: Design, temperature: float) -> MaterialScaling:
    """The material's ratios at ``temperature`` (module docstring).

    Parameters
    ----------
    design : Design
        The device (its ``youngs_modulus_tc``, ``thermal_expansion``, ``q_temperature_exponent``
        and ``reference_temperature``).
    temperature : float
        Temperature T [K], > 0 (0 only with ``q_temperature_exponent`` 0).

    Returns
    -------
    MaterialScaling

    Raises
    ------
    ValueError
        A temperature that is not a finite number >= 0, 0 K with a non-zero exponent, or one
        at which the modulus or a length would not stay positive.

    >>> from reduced_order.physics.design import Design
    >>> s = material_scaling(Design(rotor_outer_radius=3e-4), 358.15)
    >>> round((s.frequency_ratio - 1.0) / 58.15 * 1e6, 2)  # ppm/K
    -30.73
    """
    t = float(temperature)
    if not (math.isfinite(t) and t >= 0.0):
        raise ValueError(f"temperature must be a finite number >= 0 K, got {temperature!r}")
    dt = t - design.reference_temperature
    e = 1.0 + design.youngs_modulus_tc * dt
    s = 1.0 + design.thermal_expansion * dt
    n = design.q_temperature_exponent
    if n == 0.0 or dt == 0.0:
        q = 1.0
    elif t > 0.0:
        q = (design.reference_temperature / t) ** n
    else:
        raise ValueError(f"temperature must be > 0 K with q_temperature_exponent = {n:g}")
    if not (e > 0.0 and s > 0.0):
        raise ValueError(f"temperature {t:g} K is outside the material model: E(T)/E(T0) = "
                         f"{e:.3g}, L(T)/L(T0) = {s:.3g}")
    return MaterialScaling(t, e, s, q)


def design_at_temperature(design: Design, temperature: float) -> Design:
    """The design with its material, lengths and quality factors at ``temperature``.

    The lengths scale by ``s``, the moduli by ``e``, the density by ``s^-3`` (mass conserved),
    a rotor given by its mass properties keeps its mass and its inertias scale by ``s^2``; the
    quality factors by ``Q(T) / Q(T0)`` (0, which means ``Q_tilt``, stays 0). The temperature
    fields are kept: the result is the device to analyse at ``temperature``, not one to scale
    again.

    Parameters
    ----------
    design : Design
        The device at its reference temperature.
    temperature : float
        Temperature [K].

    Returns
    -------
    Design
        ``design`` itself at its reference temperature.
    """
    sc = material_scaling(design, temperature)
    if sc.is_identity:
        return design
    e, s, q = sc.modulus_ratio, sc.length_ratio, sc.quality_ratio
    changes = {name: getattr(design, name) * s for name in LENGTH_FIELDS
               if getattr(design, name) is not None}
    changes.update({name: getattr(design, name) * e for name in MODULUS_FIELDS})
    changes.update({name: getattr(design, name) * q for name in QUALITY_FIELDS})
    changes["density"] = design.density / s**3
    if design.rotor is not None:
        r = design.rotor
        changes["rotor"] = RotorMassProperties(r.mass, r.J1 * s**2, r.J2 * s**2, r.J3 * s**2)
    return design.replace(**changes)
