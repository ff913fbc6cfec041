"""Tethers of an imperfect device: deviations, skewed sections, frames and the exact tip dynamic
stiffness of four differing tethers, as arrays over a batch of devices.

See :mod:`reduced_order.physics.imperfect_device` for the model, its coordinates and the
assumptions on the skewed section. numpy and scipy only (vendored into MemsGyro.fmu).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from ..constants import CLAMPED_CLAMPED_ROOT, MAX_SKEW_RAD
from ..signals import TETHER_DEVIATION_FIELDS
from .design import Design, torsional_rigidity
from .tether import BeamProps, beam_basis

__all__ = [
    "DOF_NAMES", "DOF_UNITS", "ROM_COORDINATES", "ROM_INDEX", "DEVIATION_FIELDS",
    "NOMINAL_DIMENSIONS",
    "TetherDeviation", "SkewedSection", "skewed_section", "TetherGeometry", "TetherArrays",
    "tether_frames", "deviation_arrays", "deviations_from_arrays", "deviations_from_parameters",
    "parse_perturbation",
    "parse_perturbations",
]

#: rotor degrees of freedom, in the order of every 6-vector and 6 x 6 matrix of this module
DOF_NAMES = ("x_1", "x_2", "x_3", "theta_1", "theta_2", "theta_3")
DOF_UNITS = ("m", "m", "m", "rad", "rad", "rad")
#: coordinates of the reduced-order model (reduced_order.models.modal_model) and their indices in
#: DOF_NAMES
ROM_COORDINATES = ("theta_1", "theta_2", "theta_3", "x_1")
ROM_INDEX = (3, 4, 5, 0)
DEVIATION_FIELDS = ("length", "width", "thickness", "angle", "skew")
#: the dimensional deviation fields, each with the design field whose nominal it changes
NOMINAL_DIMENSIONS = {"length": "tether_length", "width": "tether_width",
                       "thickness": "thickness"}

_E = np.eye(3)
#: nominal azimuth of tether j's radial direction A3 (paper eq. 2), measured about E1 from E3
_NOMINAL_ANGLE = np.array([0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi])


@dataclass(frozen=True)
class TetherDeviation:
    """Deviations of one tether from the nominal design (SI units).

    Attributes
    ----------
    length : float
        Change of the tether length [m] (the anchor moves; the attachment stays at radius R).
    width : float
        Change of the in-plane width w [m].
    thickness : float
        Change of the tether thickness h [m] (the rotor is unchanged).
    angle : float
        Rotation of the tether's angular position about E1, right-handed [rad].
    skew : float
        Sidewall skew of the section [rad]: the section is a parallelogram whose top face is
        shifted by ``h tan(skew)`` towards the tether's +A2 direction (module docstring).
    """

    length: float = 0.0
    width: float = 0.0
    thickness: float = 0.0
    angle: float = 0.0
    skew: float = 0.0

    def __post_init__(self) -> None:
        for name in DEVIATION_FIELDS:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"tether deviation {name} must be a finite number, got {value!r}")
        if abs(self.skew) >= MAX_SKEW_RAD:
            raise ValueError(f"tether skew must be smaller than {math.degrees(MAX_SKEW_RAD):g} deg "
                             f"({MAX_SKEW_RAD:.4g} rad), got {self.skew!r} rad")

    def is_zero(self) -> bool:
        """True when every deviation is exactly zero."""
        return all(getattr(self, n) == 0.0 for n in DEVIATION_FIELDS)

    def to_dict(self) -> dict[str, float]:
        """The deviations as a dictionary (SI units, angles in rad)."""
        return asdict(self)


@dataclass(frozen=True)
class SkewedSection:
    """Second moments of a parallelogram (skewed) tether section (module docstring).

    Attributes
    ----------
    A : float
        Area ``w h`` [m^2].
    I11, I22, I12 : float
        Centroidal second moments in the tether axes: ``int xi1^2``, ``int xi2^2``,
        ``int xi1 xi2`` [m^4] (xi1 along A1 = E1, xi2 along A2).
    beta : float
        Rotation of the principal axes about A3 from (A1, A2) [rad].
    I_B1, I_B2 : float
        Principal second moments ``int (xi . B1)^2`` (bending with displacement along B1, near the
        out-of-plane direction) and ``int (xi . B2)^2`` [m^4].
    D : float
        St Venant torsional rigidity (eq. 28 of the rectangle w x h) [N m^2].
    """

    A: float
    I11: float
    I22: float
    I12: float
    beta: float
    I_B1: float
    I_B2: float
    D: float


def _section_arrays(w, h, skew, G):
    """Vectorised :func:`skewed_section`: arrays ``A, I11, I22, I12, beta, I_B1, I_B2, D``."""
    w, h, skew = (np.asarray(v, dtype=float) for v in (w, h, skew))
    t = np.tan(skew)
    A = w * h
    I11 = w * h**3 / 12.0
    I22 = h * w**3 / 12.0 + t * t * I11
    I12 = t * I11
    diff = I11 - I22
    with np.errstate(divide="ignore", invalid="ignore"):
        beta = np.where(I12 == 0.0, 0.0, 0.5 * np.arctan(2.0 * I12 / diff))
    c, s = np.cos(beta), np.sin(beta)
    I_B1 = c * c * I11 + 2.0 * s * c * I12 + s * s * I22
    I_B2 = s * s * I11 - 2.0 * s * c * I12 + c * c * I22
    a, b = np.minimum(w, h), np.maximum(w, h)
    D = G * b * a**3 * (1.0 / 3.0 - 0.21 * (a / b) * (1.0 - a**4 / (12.0 * b**4)))
    return A, I11, I22, I12, beta, I_B1, I_B2, D


def skewed_section(width: float, thickness: float, skew: float, shear_modulus: float
                   ) -> SkewedSection:
    """Section properties of a parallelogram section of width w, thickness h and skew s.

    Parameters
    ----------
    width, thickness : float
        w (parallel to the die) and h [m].
    skew : float
        Sidewall skew angle s [rad].
    shear_modulus : float
        G [Pa], for the torsional rigidity.

    Returns
    -------
    SkewedSection
        Exact second moments; the torsional rigidity is that of the rectangle (w, h)
        (eq. 28, :func:`reduced_order.physics.design.torsional_rigidity`).
    """
    A, I11, I22, I12, beta, IB1, IB2, _ = _section_arrays(width, thickness, skew, shear_modulus)
    return SkewedSection(A=float(A), I11=float(I11), I22=float(I22), I12=float(I12),
                         beta=float(beta), I_B1=float(IB1), I_B2=float(IB2),
                         D=torsional_rigidity(shear_modulus, width, thickness))


@dataclass(frozen=True)
class TetherGeometry:
    """One tether of an imperfect device: dimensions, frames and section.

    Attributes
    ----------
    index : int
        1 ... 4.
    length, width, thickness : float
        L_j, w_j, h_j [m].
    azimuth : float
        Angle of the radial direction A3 about E1 from E3 [rad] (nominal (j - 1) 90 deg).
    skew : float
        Sidewall skew [rad].
    frame : ndarray, shape (3, 3)
        Rows A1, A2, A3 in die axes (eq. 2, turned by the angle deviation).
    principal_frame : ndarray, shape (3, 3)
        Rows B1, B2, B3 = A3: the section's principal axes.
    attachment : ndarray, shape (3,)
        ``P_j = R A3`` [m].
    section : SkewedSection
        Section properties.
    """

    index: int
    length: float
    width: float
    thickness: float
    azimuth: float
    skew: float
    frame: np.ndarray = field(repr=False)
    principal_frame: np.ndarray = field(repr=False)
    attachment: np.ndarray = field(repr=False)
    section: SkewedSection = field(repr=False)


def tether_frames(azimuth: np.ndarray, beta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tether frames A (rows A1, A2, A3) and principal frames B, shape (..., 3, 3).

    Parameters
    ----------
    azimuth : ndarray
        Angle of each tether's radial direction A3 about E1 from E3 [rad].
    beta : ndarray
        Rotation of each section's principal axes about A3 from (A1, A2) [rad]; broadcast
        against ``azimuth``.

    Returns
    -------
    A, B : ndarray, shape (..., 3, 3)
        Rows A1, A2, A3 and B1, B2, B3 = A3, in die axes.
    """
    ca, sa = np.cos(azimuth), np.sin(azimuth)
    z, o = np.zeros_like(ca), np.ones_like(ca)
    A1 = np.stack([o, z, z], axis=-1)
    A2 = np.stack([z, ca, sa], axis=-1)
    A3 = np.stack([z, -sa, ca], axis=-1)
    cb, sb = np.cos(beta)[..., None], np.sin(beta)[..., None]
    B1 = cb * A1 + sb * A2
    B2 = -sb * A1 + cb * A2
    return np.stack([A1, A2, A3], axis=-2), np.stack([B1, B2, A3], axis=-2)


class TetherArrays:
    """Tether properties of a batch of devices as arrays of shape (n_devices, 4).

    Attributes hold the two bending planes (1: displacement along B1, 2: along B2), extension and
    torsion, and the maps ``T`` (n, 4, 6, 6) from the rotor dofs to each tether's tip coordinates
    ``(U_B1, Delta_B1, U_B2, Delta_B2, U_B3, psi)``.

    Parameters
    ----------
    design : Design
        The nominal device (tethers, rotor attachment radius, material).
    dev : dict of ndarray
        Deviations per :data:`DEVIATION_FIELDS` key (length, width, thickness [m]; angle,
        skew [rad]), each broadcastable to shape (n_devices, 4).
    """

    def __init__(self, design: Design, dev: dict[str, np.ndarray]) -> None:
        d = design
        shape = np.broadcast(*[np.asarray(dev[k]) for k in DEVIATION_FIELDS]).shape
        if len(shape) != 2 or shape[1] != 4:
            raise ValueError(f"deviation arrays must have shape (n, 4), got {shape}")
        get = {k: np.broadcast_to(np.asarray(dev[k], dtype=float), shape) for k in DEVIATION_FIELDS}
        self.L = d.tether_length + get["length"]
        self.w = d.tether_width + get["width"]
        self.h = d.thickness + get["thickness"]
        self.skew = get["skew"].copy()
        self.azimuth = _NOMINAL_ANGLE + get["angle"]
        for name, arr in (("length", self.L), ("width", self.w), ("thickness", self.h)):
            if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
                raise ValueError(f"tether {name} must stay positive after the deviations")
        if np.any(self.L >= d.attach_radius):
            raise ValueError("tether length must stay shorter than attach_radius "
                             "(anchor radius > 0)")
        if np.any(np.abs(self.skew) >= MAX_SKEW_RAD):
            raise ValueError(f"tether skew must be smaller than {math.degrees(MAX_SKEW_RAD):g} deg")
        E, G, rho, K = d.youngs_modulus, d.shear_modulus, d.density, d.shear_factor
        A, I11, I22, I12, beta, IB1, IB2, D = _section_arrays(self.w, self.h, self.skew, G)
        self.A, self.I11, self.I22, self.I12, self.beta = A, I11, I22, I12, beta
        self.EI1, self.EI2 = E * IB1, E * IB2
        self.rhoI1, self.rhoI2 = rho * IB1, rho * IB2
        self.KGA = K * G * A
        self.lam = rho * A
        self.EA = E * A
        self.D = D
        self.rho_Ip = rho * (I11 + I22)
        self.rho, self.E = rho, E
        self.frame, self.principal = tether_frames(self.azimuth, beta)
        P = d.attach_radius * self.frame[..., 2, :]
        self.P = P
        B1, B2, B3 = (self.principal[..., i, :] for i in range(3))
        n = shape[0]
        T = np.zeros((n, 4, 6, 6))
        T[..., 0, :3], T[..., 0, 3:] = B1, np.cross(P, B1)
        T[..., 1, 3:] = -B2
        T[..., 2, :3], T[..., 2, 3:] = B2, np.cross(P, B2)
        T[..., 3, 3:] = B1
        T[..., 4, :3], T[..., 4, 3:] = B3, np.cross(P, B3)
        T[..., 5, 3:] = B3
        self.T = T
        self.n = n

    def take(self, idx: np.ndarray) -> TetherArrays:
        """The sub-batch ``idx`` (a shallow copy with every per-device array sliced).

        Parameters
        ----------
        idx : ndarray or slice
            Index of the devices to keep (integer or boolean array, or slice).

        Returns
        -------
        TetherArrays
            The selected devices.
        """
        new = object.__new__(TetherArrays)
        for k, v in self.__dict__.items():
            new.__dict__[k] = v[idx] if isinstance(v, np.ndarray) and v.ndim >= 1 else v
        new.n = len(np.arange(self.n)[idx])
        return new

    def local_stiffness(self, omega: np.ndarray) -> np.ndarray:
        """Tip dynamic stiffness of every tether in its tip coordinates, shape (n, 4, 6, 6).

        Units mix N/m, N, N m/rad like the coordinates.

        Parameters
        ----------
        omega : ndarray, shape (n,)
            Circular frequency of each device [rad/s].
        """
        w = np.broadcast_to(np.asarray(omega, dtype=float)[:, None], self.L.shape)
        K = np.zeros(self.L.shape + (6, 6))
        K[..., 0:2, 0:2] = _timoshenko_tip(w, self.EI1, self.KGA, self.lam, self.rhoI1, self.L)
        K[..., 2:4, 2:4] = _timoshenko_tip(w, self.EI2, self.KGA, self.lam, self.rhoI2, self.L)
        K[..., 4, 4] = _rod_tip(w * np.sqrt(self.rho / self.E), self.EA, self.L)
        K[..., 5, 5] = _rod_tip(w * np.sqrt(self.rho_Ip / self.D), self.D, self.L)
        return K

    def dynamic_stiffness(self, omega: np.ndarray) -> np.ndarray:
        """``K(omega) = sum_j T_j^T K_j T_j``, shape (n, 6, 6), dofs :data:`DOF_NAMES`.

        Parameters
        ----------
        omega : ndarray, shape (n,)
            Circular frequency of each device [rad/s].
        """
        Kl = self.local_stiffness(omega)
        return np.einsum("njai,njab,njbk->nik", self.T, Kl, self.T)

    def static_stiffness(self) -> np.ndarray:
        """Closed-form static stiffness ``K(0)``, shape (n, 6, 6).

        Per bending plane the inverse of the clamped Timoshenko cantilever's tip flexibility
        ``[[L^3/(3 EI) + L/KGA, -L^2/(2 EI)], [-L^2/(2 EI), L/EI]]`` (as
        :meth:`reduced_order.physics.modes.Family.static_stiffness`); ``EA / L`` and ``D / L``.
        """
        L = self.L
        Kl = np.zeros(L.shape + (6, 6))
        for sl, EI in ((slice(0, 2), self.EI1), (slice(2, 4), self.EI2)):
            flex = np.empty(L.shape + (2, 2))
            flex[..., 0, 0] = L**3 / (3.0 * EI) + L / self.KGA
            flex[..., 0, 1] = flex[..., 1, 0] = -L**2 / (2.0 * EI)
            flex[..., 1, 1] = L / EI
            Kl[..., sl, sl] = np.linalg.inv(flex)
        Kl[..., 4, 4] = self.EA / L
        Kl[..., 5, 5] = self.D / L
        return np.einsum("njai,njab,njbk->nik", self.T, Kl, self.T)

    def first_pole_lower_bound(self) -> np.ndarray:
        """A lower bound of each device's lowest clamped-clamped tether frequency [rad/s].

        Half the smallest Euler-Bernoulli bending estimate ``4.73^2 / L^2 sqrt(EI / lam)``
        (shear and rotary inertia lower it by well under a factor 2 for these slender tethers),
        and the exact torsion and extension poles ``pi c / L``.
        """
        eb = (CLAMPED_CLAMPED_ROOT**2 / self.L**2
              * np.sqrt(np.minimum(self.EI1, self.EI2) / self.lam))
        tor = np.pi / self.L * np.sqrt(self.D / self.rho_Ip)
        ax = np.pi / self.L * np.sqrt(self.E / self.rho)
        return np.min(np.minimum(0.5 * eb, np.minimum(tor, ax)), axis=1)


def _timoshenko_tip(omega, EI, KGA, lam, rhoI, L) -> np.ndarray:
    """Exact 2 x 2 tip dynamic stiffness of clamped Timoshenko beams, elementwise over arrays.

    Same formulas as :func:`reduced_order.physics.tether.tip_dynamic_stiffness` (``[n(L), m(L)] = K
    [U(L), Delta(L)]``, ``n = KGA (Delta + U')``, ``m = EI Delta'``), with the properties given as
    arrays broadcast against ``omega``.
    """
    t = beam_basis(omega, BeamProps(EI=EI, KGA=KGA, lam=lam, rhoI=rhoI, L=L), L)
    P = np.stack([t["U"], t["D"]], axis=-2)
    F = np.stack([KGA[..., None] * (t["D"] + t["dU"]), EI[..., None] * t["dD"]], axis=-2)
    return F @ np.linalg.inv(P)


def _rod_tip(k: np.ndarray, rigidity: np.ndarray, L: np.ndarray) -> np.ndarray:
    """``rigidity k cot(k L)``: exact tip stiffness of a clamped rod (extension or torsion)."""
    kL = k * L
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.abs(kL) > 1e-6, rigidity / L * kL / np.tan(kL),
                        rigidity / L * (1.0 - kL**2 / 3.0))


def deviation_arrays(deviations: Sequence[TetherDeviation]) -> dict[str, np.ndarray]:
    """Deviation arrays of shape (1, 4) for one device (the input of :class:`TetherArrays`).

    Parameters
    ----------
    deviations : sequence of 4 TetherDeviation
        Deviations of tethers 1 ... 4.

    Returns
    -------
    dict of ndarray
        One array per :data:`DEVIATION_FIELDS` key (SI: m, rad).
    """
    return {k: np.array([[getattr(t, k) for t in deviations]], dtype=float)
            for k in DEVIATION_FIELDS}


def deviations_from_arrays(arrays: dict[str, np.ndarray], i: int) -> tuple[TetherDeviation, ...]:
    """The four :class:`TetherDeviation` of sample ``i`` of deviation arrays of shape (n, 4).

    Parameters
    ----------
    arrays : dict of ndarray
        Deviation arrays of shape (n, 4), keys among :data:`DEVIATION_FIELDS` (SI: m, rad).
    i : int
        Sample index.

    Returns
    -------
    tuple of TetherDeviation
        One per tether (four).
    """
    return tuple(TetherDeviation(**{k: float(np.asarray(arrays[k])[i, j]) for k in arrays})
                 for j in range(4))




def deviations_from_parameters(design: Design, values: dict[str, float]
                               ) -> tuple[TetherDeviation, ...]:
    """The four :class:`TetherDeviation` from the FMU parameters ``tether<j>_<kind>``.

    Each parameter's own range is its declaration's
    (:data:`reduced_order.signals.TETHER_DEVIATIONS`); checked here are the relations to the
    nominal design: every dimension stays positive and every anchor outside the centre.

    Parameters
    ----------
    design : Design
        The nominal design.
    values : dict of str to float
        Every name of :data:`reduced_order.signals.TETHER_DEVIATION_FIELDS` [m, rad].

    Returns
    -------
    tuple of TetherDeviation
        One per tether.

    Raises
    ------
    ValueError
        Naming the first parameter that breaks a relation, and the relation.
    """
    fields_ = {j: {} for j in range(1, 5)}
    for name, j, kind in TETHER_DEVIATION_FIELDS:
        v = float(values[name])
        fields_[j][kind] = v
        if kind in NOMINAL_DIMENSIONS:
            nominal = NOMINAL_DIMENSIONS[kind]
            size = getattr(design, nominal)
            if not size + v > 0.0:
                raise ValueError(f"parameter '{name}' must be larger than -{nominal} "
                                 f"({-size:g} m): the tether's {kind} stays positive "
                                 f"(got {v!r})")
        if kind == "length" and not design.tether_length + v < design.attach_radius:
            raise ValueError(f"parameter '{name}' must be smaller than attach_radius - "
                             f"tether_length ({design.attach_radius - design.tether_length:g} "
                             f"m): the anchor stays outside the centre (got {v!r})")
    return tuple(TetherDeviation(**fields_[j]) for j in range(1, 5))


# ------------------------------------------------------------------ perturbation specs (text)
_SPEC = re.compile(
    r"^\s*tether(?P<j>\d+)\.(?P<field>[a-z]+)\s*=\s*"
    r"(?P<value>[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)\s*"
    r"(?P<unit>%|um|\u00b5m|nm|deg|rad)?\s*$")
_LENGTH_UNITS = {"um": 1e-6, "\u00b5m": 1e-6, "nm": 1e-9}
_ANGLE_UNITS = {"deg": math.pi / 180.0, "rad": 1.0}
SPEC_GRAMMAR = ("tether<1-4>.<length|width|thickness|angle|skew>=<value><unit> with unit %, um "
                "or nm (length, width, thickness) or deg, rad (angle, skew)")


def parse_perturbation(spec: str, design: Design) -> tuple[int, str, float]:
    """Parse one perturbation spec into ``(tether index 1..4, field, SI value)``.

    Grammar :data:`SPEC_GRAMMAR`, e.g. ``"tether1.width=-1%"`` (``%`` of the nominal length,
    width or thickness of ``design``), ``"tether2.angle=0.5deg"``, ``"tether4.length=+0.3um"``.

    Parameters
    ----------
    spec : str
        One perturbation, e.g. ``"tether1.width=-1%"``.
    design : Design
        Nominal design (for ``%`` of the nominal dimension).

    Returns
    -------
    tuple
        ``(j, field, value)``: tether index 1..4, a :data:`DEVIATION_FIELDS` name, SI value.

    Raises
    ------
    ValueError
        One-line message naming the bad part.
    """
    m = _SPEC.match(str(spec))
    if m is None:
        raise ValueError(f"bad perturbation {spec!r}: expected {SPEC_GRAMMAR}")
    j, name, unit = int(m["j"]), m["field"], m["unit"]
    if not 1 <= j <= 4:
        raise ValueError(f"bad perturbation {spec!r}: the tether index must be 1 to 4")
    if name not in DEVIATION_FIELDS:
        raise ValueError(f"bad perturbation {spec!r}: the field must be one of "
                         f"{', '.join(DEVIATION_FIELDS)}")
    value = float(m["value"])
    if not math.isfinite(value):
        raise ValueError(f"bad perturbation {spec!r}: the value must be finite")
    if unit is None:
        raise ValueError(f"bad perturbation {spec!r}: a unit is required ({SPEC_GRAMMAR})")
    if name in ("angle", "skew"):
        if unit not in _ANGLE_UNITS:
            raise ValueError(f"bad perturbation {spec!r}: {name} takes deg or rad, not {unit}")
        return j, name, value * _ANGLE_UNITS[unit]
    if unit in _ANGLE_UNITS:
        raise ValueError(f"bad perturbation {spec!r}: {name} takes %, um or nm, not {unit}")
    if unit == "%":
        nominal = {"length": design.tether_length, "width": design.tether_width,
                   "thickness": design.thickness}[name]
        return j, name, 0.01 * value * nominal
    return j, name, value * _LENGTH_UNITS[unit]


def parse_perturbations(specs: Sequence[str] | None, design: Design
                        ) -> tuple[TetherDeviation, ...]:
    """The four tethers' deviations from perturbation specs (each field at most once).

    Parameters
    ----------
    specs : sequence of str or None
        Perturbation specs (:func:`parse_perturbation`); ``None`` or empty: no deviation.
    design : Design
        Nominal design.

    Returns
    -------
    tuple of TetherDeviation
        One per tether (four).

    Raises
    ------
    ValueError
        For a bad spec, a field given twice, or a deviation that makes a tether invalid.
    """
    values: list[dict[str, float]] = [{} for _ in range(4)]
    for spec in specs or ():
        j, name, v = parse_perturbation(spec, design)
        if name in values[j - 1]:
            raise ValueError(f"bad perturbation {spec!r}: tether{j}.{name} is given twice")
        values[j - 1][name] = v
    devs = tuple(TetherDeviation(**v) for v in values)
    for j, d in enumerate(devs, start=1):
        for name, nominal in (("length", design.tether_length), ("width", design.tether_width),
                              ("thickness", design.thickness)):
            if nominal + getattr(d, name) <= 0.0:
                raise ValueError(f"perturbation: tether{j}.{name} would not be positive")
        if design.tether_length + d.length >= design.attach_radius:
            raise ValueError(f"perturbation: tether{j}.length would reach the rotor centre")
    return devs
