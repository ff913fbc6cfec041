"""Device description: the validated design of the dual-axis gyroscope (SI units).

The defaults of :class:`Design` are Table 1 of the paper. The paper does not give the rotor's
mass or inertias, so a design carries its rotor either as a perforated flat annulus
(``rotor_outer_radius``, ``rotor_fill_factor``) or directly as :class:`RotorMassProperties`.
The presets (``paper``, ``solid-annulus``) fit the annulus to the paper's computed
frequencies; they live in :mod:`reduced_order.physics.presets` because the fit needs the modal
solver.

Standard library only; vendored into the MemsGyro FMU.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

from ..signals import Signal, interval_text

__all__ = ["RotorMassProperties", "Design", "SectionProperties", "section_properties",
           "torsional_rigidity", "range_text", "check_in_range", "FIELD_ORDER"]

#: the order relations between fields, ``(smaller, larger, why)``: each field's own range
#: cannot express them, so :class:`Design` checks them (the ranges are such that both ends of
#: every range can satisfy them: the smaller field's range ends below the larger's at both ends)
FIELD_ORDER = (
    ("tether_length", "attach_radius", "the anchors sit at radius R - L > 0"),
    ("attach_radius", "rotor_outer_radius", "the rotor's rim lies outside the attachment"),
)


def range_text(spec: dict[str, Any]) -> str:
    """``"in [1e-06, 0.004] m"``: the allowed range of a field as text (from its metadata).

    Parameters
    ----------
    spec : dict
        Field metadata of :class:`Design`: ``unit`` (``"1"``: none) and ``bounds``
        ``(low, high)``, both ends included.

    Returns
    -------
    str
        The interval followed by the unit.
    """
    return "in " + interval_text(*spec["bounds"], spec["unit"])


def check_in_range(name: str, value: Any, spec: dict[str, Any]) -> None:
    """Raise ``ValueError`` naming ``name`` unless ``value`` is a finite number in its range.

    Parameters
    ----------
    name : str
        Field name, for the error message.
    value : object
        Value to check, in the field's unit (booleans are rejected).
    spec : dict
        Field metadata with ``bounds``, as for :func:`range_text`.

    Raises
    ------
    ValueError
        If ``value`` is not a finite real number within the bounds.
    """
    lo, hi = spec["bounds"]
    ok = (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
          and lo <= value <= hi)
    if not ok:
        raise ValueError(f"{name} must be a finite number {range_text(spec)}, got {value!r}")


def _check_positive(obj: Any, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(obj, name)
        if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0.0:
            raise ValueError(f"{name} must be a finite positive number, got {value!r}")


@dataclass(frozen=True)
class RotorMassProperties:
    """Rigid-rotor mass properties about its centre of mass, in the die axes.

    Parameters
    ----------
    mass : float
        Rotor mass m [kg].
    J1 : float
        Principal moment of inertia about E1 (out of plane, the drive axis) [kg m^2].
    J2, J3 : float
        Principal moments of inertia about the in-plane axes E2, E3 [kg m^2].
    """

    mass: float
    J1: float
    J2: float
    J3: float

    def __post_init__(self) -> None:
        _check_positive(self, ("mass", "J1", "J2", "J3"))
        J = sorted((self.J1, self.J2, self.J3))
        if J[2] > J[0] + J[1] * (1.0 + 1e-12):
            raise ValueError(
                f"rotor inertias J1={self.J1!r}, J2={self.J2!r}, J3={self.J3!r} violate the "
                "triangle inequality of a rigid body"
            )

    @classmethod
    def annulus(
        cls, inner_radius: float, outer_radius: float, thickness: float, density: float,
        fill_factor: float = 1.0,
    ) -> RotorMassProperties:
        """Mass properties of a flat perforated annulus.

        ``m = phi rho h pi (Ro^2 - R^2)``, ``J1 = m (Ro^2 + R^2) / 2``,
        ``J2 = J3 = J1 / 2 + m h^2 / 12``.

        Parameters
        ----------
        inner_radius, outer_radius : float
            Radii R and Ro of the annulus [m].
        thickness : float
            Rotor thickness h [m].
        density : float
            Density rho [kg/m^3].
        fill_factor : float
            Areal fill factor phi in (0, 1] (release holes) [1].
        """
        m = fill_factor * density * thickness * math.pi * (outer_radius**2 - inner_radius**2)
        J1 = 0.5 * m * (outer_radius**2 + inner_radius**2)
        J2 = 0.5 * J1 + m * thickness**2 / 12.0
        return cls(mass=m, J1=J1, J2=J2, J3=J2)


def _spec(unit: str, description: str, low: float, high: float) -> dict[str, Any]:
    return {"unit": unit, "description": description, "bounds": (low, high)}


@dataclass(frozen=True)
class Design:
    """Geometry, material and damping of the gyroscope (SI units; defaults = Table 1).

    Field names are the FMU parameter names. Each numeric field declares its unit,
    description and physically meaningful range, both ends included, in its metadata
    (:meth:`parameters`); the FMU parameters (their ``min`` and ``max``) and the CLI's ``--set``
    take them from there. The ranges span MEMS practice generously: films from 10 nm, rotors up
    to the 10 mm of the largest MEMS dies (the tethers inside the attachment inside the rim,
    :data:`FIELD_ORDER`), moduli from soft polymers (1 MPa) to diamond (1.2 TPa), densities from
    aerogels to osmium, quality factors from overdamped (0.1) to the best vacuum-packaged
    resonators (1e9).

    Parameters
    ----------
    attach_radius : float
        Radius R of the tether-rotor attachment [m].
    tether_length : float
        Tether length L; the anchors sit at radius R - L [m].
    thickness : float
        Tether and rotor thickness h (along E1) [m].
    tether_width : float
        In-plane tether width w [m].
    youngs_modulus : float
        E [Pa].
    poissons_ratio : float
        nu, in [-1, 0.5] [1] (the stability limits of an isotropic solid).
    shear_modulus : float
        G [Pa] (Table 1 gives it independently of E and nu).
    density : float
        rho [kg/m^3].
    shear_factor : float
        Shear correction factor K [1].
    rotor_outer_radius : float or None
        Outer radius Ro > R of the annular rotor [m]; ``None`` when ``rotor`` is given.
    rotor_fill_factor : float
        Areal fill factor phi in [0.01, 1] of the annulus [1].
    rotor : RotorMassProperties or None
        Rotor given directly by its mass properties; overrides the annulus.
    Q_drive, Q_tilt, Q_bounce : float
        Quality factors of the first drive, tilt and bounce modes [1].
    Q_tilt_2, Q_tilt_3 : float
        Anisodamping: quality factors of the tilt pair along its two damping
        principal axes [1]; 0 (default) means ``Q_tilt``, so a design that sets neither has the
        isotropic tilt damping of the reduced-order model (:attr:`tilt_quality_factors`).
    damping_axis_angle : float
        Angle about E1 from E2 to the first damping principal axis of the tilt pair [rad]
        (default 0: the damping axes are the die axes).
    damping_coupling_2, damping_coupling_3 : float
        Drive-tilt damping coupling kappa_k [1]: the damping matrix gets
        ``C_1k = C_k1 = kappa_k sqrt(C_11 C_kk)`` (k = 2, 3: theta_2, theta_3), the force on a
        tilt in phase with the drive velocity; it reads as a rate bias on the axis whose
        Coriolis torque acts on that tilt, ``C_12 / g`` on ``rate_3_est`` and ``-C_13 / g`` on
        ``rate_2_est``, in open loop and in force rebalance alike (default 0).
    youngs_modulus_tc : float
        Temperature coefficient of Young's modulus [1/K]: ``E(T) = E (1 + tc (T - T0))``, and
        the shear modulus with it (default -64e-6 /K, single-crystal silicon).
    thermal_expansion : float
        Linear thermal expansion coefficient alpha [1/K]: every length scales by
        ``1 + alpha (T - T0)``, the mass conserved (default 2.6e-6 /K, silicon).
    q_temperature_exponent : float
        Exponent n of the quality factors over temperature, ``Q(T) = Q (T0 / T)^n`` [1]
        (default 0: Q independent of temperature).
    reference_temperature : float
        Temperature T0 at which the other fields hold [K] (default 300 K).
    rotor_model : float
        Rotor model of the tilt and bounce modes [1]: 0 (default) the rigid rotor, 1 the
        elastic one (the annulus as a Kirchhoff plate on the four tethers,
        :mod:`reduced_order.physics.elastic_rotor`); the drive keeps the rigid rotor. An
        elastic rotor needs the annulus (not ``rotor``).
    rotor_bending_factor : float
        Bending stiffness of the elastic rotor as a factor on the solid plate's
        ``E h^3 / (12 (1 - nu^2))`` [1]; 0 (default) means the fill factor.
    """

    attach_radius: float = field(default=250e-6, metadata=_spec(
        "m", "radius R of the tether-rotor attachment (> tether_length)", 1e-6, 4e-3))
    tether_length: float = field(default=120e-6, metadata=_spec(
        "m", "tether length L (anchors at radius R - L)", 1e-7, 3e-3))
    thickness: float = field(default=2.3e-6, metadata=_spec(
        "m", "tether and rotor thickness h", 1e-8, 1e-3))
    tether_width: float = field(default=2.1e-6, metadata=_spec(
        "m", "tether width w", 1e-8, 1e-3))
    youngs_modulus: float = field(default=160e9, metadata=_spec(
        "Pa", "Young's modulus E", 1e6, 1.2e12))
    poissons_ratio: float = field(default=0.3, metadata=_spec(
        "1", "Poisson's ratio nu", -1.0, 0.5))
    shear_modulus: float = field(default=61.5e9, metadata=_spec(
        "Pa", "shear modulus G", 3e5, 1.2e12))
    density: float = field(default=2300.0, metadata=_spec(
        "kg/m3", "density rho (down to 1e-6 for the massless-tether limit)", 1e-6,
        2.5e4))
    shear_factor: float = field(default=1.0, metadata=_spec(
        "1", "shear correction factor K", 0.1, 2.0))
    rotor_outer_radius: float | None = field(default=None, metadata=_spec(
        "m", "outer radius Ro of the annular rotor (> attach_radius)", 2e-6, 5e-3))
    rotor_fill_factor: float = field(default=1.0, metadata=_spec(
        "1", "areal fill factor of the perforated rotor", 0.01, 1.0))
    rotor: RotorMassProperties | None = None
    Q_drive: float = field(default=1000.0, metadata=_spec(
        "1", "quality factor of the drive mode", 0.1, 1e9))
    Q_tilt: float = field(default=1000.0, metadata=_spec(
        "1", "quality factor of the tilt modes", 0.1, 1e9))
    Q_bounce: float = field(default=1000.0, metadata=_spec(
        "1", "quality factor of the bounce mode", 0.1, 1e9))
    Q_tilt_2: float = field(default=0.0, metadata=_spec(
        "1", "quality factor of the tilt pair along its first damping axis (0: Q_tilt; else "
        ">= 0.1)", 0.0, 1e9))
    Q_tilt_3: float = field(default=0.0, metadata=_spec(
        "1", "quality factor of the tilt pair along its second damping axis (0: Q_tilt; else "
        ">= 0.1)", 0.0, 1e9))
    damping_axis_angle: float = field(default=0.0, metadata=_spec(
        "rad", "angle about E1 from E2 to the tilt pair's first damping axis", -math.pi / 2,
        math.pi / 2))
    damping_coupling_2: float = field(default=0.0, metadata=_spec(
        "1", "drive-tilt damping coupling kappa_2: C_12 = kappa_2 sqrt(C_11 C_22)", -0.5, 0.5))
    damping_coupling_3: float = field(default=0.0, metadata=_spec(
        "1", "drive-tilt damping coupling kappa_3: C_13 = kappa_3 sqrt(C_11 C_33)", -0.5, 0.5))
    youngs_modulus_tc: float = field(default=-64e-6, metadata=_spec(
        "1/K", "temperature coefficient of Young's and the shear modulus", -1e-3, 1e-3))
    thermal_expansion: float = field(default=2.6e-6, metadata=_spec(
        "1/K", "linear thermal expansion coefficient of every length", -1e-4, 1e-4))
    q_temperature_exponent: float = field(default=0.0, metadata=_spec(
        "1", "exponent n of the quality factors, Q(T) = Q (T0/T)^n", -5.0, 5.0))
    reference_temperature: float = field(default=300.0, metadata=_spec(
        "K", "temperature T0 at which the design's values hold", 1.0, 1000.0))
    rotor_model: float = field(default=0.0, metadata=_spec(
        "1", "rotor model of the tilt and bounce modes (0: rigid, 1: elastic plate)", 0.0, 1.0))
    rotor_bending_factor: float = field(default=0.0, metadata=_spec(
        "1", "bending stiffness of the elastic rotor over the solid plate's (0: the fill "
        "factor)", 0.0, 1e4))

    def __post_init__(self) -> None:
        for f in fields(self):
            if "bounds" in f.metadata and not (f.name == "rotor_outer_radius" and
                                               getattr(self, f.name) is None):
                check_in_range(f.name, getattr(self, f.name), f.metadata)
        q_min = next(f for f in fields(self) if f.name == "Q_tilt").metadata["bounds"][0]
        for name in ("Q_tilt_2", "Q_tilt_3"):
            value = getattr(self, name)
            if value != 0.0 and value < q_min:
                raise ValueError(f"{name} must be 0 (= Q_tilt) or at least {q_min:g}, "
                                 f"got {value!r}")
        if self.rotor_model not in (0.0, 1.0):
            raise ValueError(f"rotor_model must be 0 (rigid) or 1 (elastic), got "
                             f"{self.rotor_model!r}")
        if self.rotor_model == 1.0 and self.rotor is not None:
            raise ValueError("a rotor given by its mass properties cannot be elastic")
        if self.rotor is None and self.rotor_outer_radius is None:
            raise ValueError(
                "rotor_outer_radius is required when no rotor mass properties are given "
                "(or use reduced_order.preset('paper'))"
            )
        for small, large, why in FIELD_ORDER:
            a, b = getattr(self, small), getattr(self, large)
            if a is not None and b is not None and not a < b:
                raise ValueError(f"{small} ({a!r} m) must be smaller than {large} ({b!r} m): "
                                 f"{why}")

    @classmethod
    def parameters(cls) -> tuple[Signal, ...]:
        """The numeric fields as :class:`~reduced_order.signals.Signal` (name, unit, description
        with the allowed range, the range as ``minimum`` and ``maximum``): the FMU parameters and
        the CLI's ``--set`` fields.

        >>> p = Design.parameters()[0]
        >>> p.name, p.minimum, p.maximum
        ('attach_radius', 1e-06, 0.004)
        """
        return tuple(Signal(f.name, f.metadata["unit"],
                            f"{f.metadata['description']}, {range_text(f.metadata)}",
                            minimum=f.metadata["bounds"][0], maximum=f.metadata["bounds"][1])
                     for f in fields(cls) if "unit" in f.metadata)

    def parameter_values(self) -> dict[str, float]:
        """The values of :meth:`parameters` by name [SI]: MemsGyro.fmu's design parameters.

        >>> from reduced_order import preset
        >>> preset("paper").parameter_values()["tether_width"]
        2.1e-06
        """
        return {p.name: float(getattr(self, p.name)) for p in self.parameters()}

    @property
    def rotor_mass_properties(self) -> RotorMassProperties:
        """The rotor's mass and principal inertias [kg, kg m^2]."""
        if self.rotor is not None:
            return self.rotor
        return RotorMassProperties.annulus(
            self.attach_radius, float(self.rotor_outer_radius), self.thickness, self.density,
            self.rotor_fill_factor,
        )

    @property
    def tilt_quality_factors(self) -> tuple[float, float]:
        """``(Q_tilt_2, Q_tilt_3)`` with 0 replaced by ``Q_tilt`` [1]."""
        return (self.Q_tilt_2 or self.Q_tilt, self.Q_tilt_3 or self.Q_tilt)

    @property
    def elastic_rotor(self) -> bool:
        """Whether the tilt and bounce modes take the elastic (plate) rotor."""
        return self.rotor_model == 1.0

    @property
    def rotor_bending(self) -> float | None:
        """The elastic rotor's bending factor [1]; ``None`` for the fill factor (0)."""
        return self.rotor_bending_factor or None

    def replace(self, **changes: Any) -> Design:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-ready dictionary (SI units)."""
        return asdict(self)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Names of the design fields (the FMU parameter names, plus ``rotor``)."""
        return tuple(f.name for f in fields(cls))


@dataclass(frozen=True)
class SectionProperties:
    """Rectangular tether section, for a section of width w and thickness h.

    Attributes
    ----------
    A : float
        Area h w [m^2].
    I1 : float
        h w^3 / 12, about A1 = E1: in-plane bending (drive) [m^4].
    I2 : float
        w h^3 / 12: out-of-plane bending (tilt, bounce) [m^4].
    y11, y22 : float
        Director inertias y^11 = I2/A, y^22 = I1/A [m^2].
    lam : float
        Mass per unit length lambda = rho A [kg/m].
    D : float
        St Venant torsional rigidity, eq. (28) with the smaller side as w [N m^2].
    EI1, EI2, KGA : float
        Bending rigidities [N m^2] and shear rigidity K G A [N].
    rho_I1, rho_I2 : float
        Rotary inertias per unit length rho I1 = lam y22, rho I2 = lam y11 [kg m].
    """

    A: float
    I1: float
    I2: float
    y11: float
    y22: float
    lam: float
    D: float
    EI1: float
    EI2: float
    KGA: float
    rho_I1: float
    rho_I2: float


def torsional_rigidity(shear_modulus: float, width: float, thickness: float) -> float:
    """St Venant torsional rigidity of a rectangle, eq. (28) of the paper [N m^2].

    ``D = G b a^3 (1/3 - 0.21 (a/b) (1 - a^4 / (12 b^4)))`` with a the smaller and b the larger
    side (the paper writes w for a and h for b; Table 1 has w < h).

    Parameters
    ----------
    shear_modulus : float
        Shear modulus G [Pa].
    width, thickness : float
        Sides of the rectangle [m] (either order).

    Returns
    -------
    float
        Torsional rigidity D [N m^2].
    """
    a, b = sorted((width, thickness))
    return shear_modulus * b * a**3 * (1.0 / 3.0 - 0.21 * (a / b) * (1.0 - a**4 / (12.0 * b**4)))


def section_properties(design: Design) -> SectionProperties:
    """Section properties of the (identical) tethers of ``design``.

    Parameters
    ----------
    design : Design
        The device (tether width and thickness, material).

    Returns
    -------
    SectionProperties
        Areas, inertias and rigidities of the tether section (SI).
    """
    h, w = design.thickness, design.tether_width
    A = h * w
    I1 = h * w**3 / 12.0
    I2 = w * h**3 / 12.0
    lam = design.density * A
    return SectionProperties(
        A=A, I1=I1, I2=I2, y11=I2 / A, y22=I1 / A, lam=lam,
        D=torsional_rigidity(design.shear_modulus, w, h),
        EI1=design.youngs_modulus * I1, EI2=design.youngs_modulus * I2,
        KGA=design.shear_factor * design.shear_modulus * A,
        rho_I1=design.density * I1, rho_I2=design.density * I2,
    )
