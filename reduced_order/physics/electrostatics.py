"""Electrostatic spring softening from biased sense electrodes under the rotor.

Parallel-plate model
--------------------
Electrodes on the substrate lie a gap ``g0`` below the rotor's underside. Each electrode ``k`` is
an annular sector: radii ``r1 <= rho <= r2``, azimuth ``phi`` within ``span / 2`` of its centre
``phi_k`` (azimuth measured about E1 from E2 towards E3: ``X2 = rho cos(phi)``,
``X3 = rho sin(phi)``), held at the bias ``V_k`` against the rotor. The rotor's small motion
``q = (x1, x2, x3, theta1, theta2, theta3)`` (dofs of
:mod:`reduced_order.physics.imperfect_device`, E1 pointing
away from the substrate) changes the local gap to

    g = g0 + w,   w(X2, X3) = x1 + theta2 X3 - theta3 X2,

and the electrostatic co-energy is ``W* = sum_k 1/2 eps V_k^2 int_k phi_f dA / g``. At constant
voltage the force on the rotor is ``dW*/dq`` (attractive) and the stiffness is

    K_ij = -d^2 W*/dq_i dq_j = -sum_k eps V_k^2 / g0^3 int_k phi_f n_i n_j dA,
    n = dw/dq = (1, 0, 0, 0, X3, -X2),

negative semi-definite: it softens bounce and tilt; drive (theta1) and the in-plane translations
do not change the gap and are unaffected.

Elastic rotor
-------------
For the plate rotor of :mod:`reduced_order.physics.elastic_modes` the gap change is the plate's
deflection ``w(r, theta)`` of a mode at unit rotor motion, and the same co-energy gives the modal
stiffness ``k_ab = -sum_k eps V_k^2 phi_f / g0^3 int_k w_a w_b dA``
(:func:`modal_electrostatic_stiffness`): the harmonics ``cos(n theta)``, ``sin(n theta)`` of a
mode couple over the electrodes' spans (:func:`angular_products`, closed form). For the rigid
shapes it is ``K6``.

Assumptions: small motion about the operating gap ``g0`` (linearised; ``g0`` is the gap at the
operating point, i.e. after any static sag, which :func:`electrostatic_stiffness` reports); no
fringing fields; the rotor is a grounded conductor, flat at rest (rigid, or the plate's small
deflection); the electrode overlaps the rotor only where the rotor exists (radii clipped to
``[R, Ro]`` of the annular rotor), and the release holes reduce the facing area by the rotor's
areal fill factor ``phi_f``; the bias is DC (an AC pick-off signal small against it); the static
attraction and its moments are reported, not fed back into the tether model (the tethers are
linear, so a static sag does not change their stiffness).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..constants import ELECTRODE_GAP, EPSILON_0
from .design import Design

if TYPE_CHECKING:
    from .elastic_modes import ElasticModalMode

__all__ = ["EPSILON_0", "Electrodes", "electrostatic_stiffness", "sector_moments", "facing_extent",
           "angular_products", "modal_electrostatic_stiffness"]

#: vacuum permittivity [F/m]
_QUADRANTS = (0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi)


@dataclass(frozen=True)
class Electrodes:
    """Sense electrodes under the rotor (SI units; angles in rad).

    Attributes
    ----------
    gap : float
        Operating gap g0 between the rotor's underside and the electrodes [m].
    bias : float or tuple of float
        DC voltage of every electrode against the grounded rotor, or one per electrode [V].
    inner_radius, outer_radius : float or None
        Radial extent r1, r2 of the electrodes [m]; ``None``: the rotor's attachment radius R and
        outer radius Ro.
    span : float
        Angular span of each electrode [rad].
    centres : tuple of float
        Azimuths of the electrode centres about E1 from E2 towards E3 [rad]; default four
        quadrant pads at 0, 90, 180, 270 deg.
    fill_factor : float or None
        Areal fill factor of the facing rotor surface; ``None``: the design's rotor fill factor.
    permittivity : float
        Permittivity of the gap [F/m] (vacuum package: EPSILON_0).
    """

    gap: float = ELECTRODE_GAP
    bias: float | tuple[float, ...] = 0.0
    inner_radius: float | None = None
    outer_radius: float | None = None
    span: float = math.radians(80.0)
    centres: tuple[float, ...] = _QUADRANTS
    fill_factor: float | None = None
    permittivity: float = EPSILON_0

    def __post_init__(self) -> None:
        for name in ("gap", "span", "permittivity"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0.0:
                raise ValueError(f"electrode {name} must be a finite positive number, got {v!r}")
        if self.span > 2.0 * math.pi:
            raise ValueError(f"electrode span must be at most 2 pi, got {self.span!r}")
        if len(self.centres) == 0:
            raise ValueError("at least one electrode centre is needed")
        if not all(math.isfinite(c) for c in self.centres):
            raise ValueError("electrode centres must be finite angles")
        if self.fill_factor is not None and not 0.0 < self.fill_factor <= 1.0:
            raise ValueError(f"electrode fill_factor must lie in (0, 1], got {self.fill_factor!r}")
        for v in self.voltages:
            if not math.isfinite(v):
                raise ValueError(f"electrode bias must be finite, got {self.bias!r}")

    @property
    def voltages(self) -> tuple[float, ...]:
        """One bias per electrode [V]."""
        if isinstance(self.bias, (int, float)):
            return (float(self.bias),) * len(self.centres)
        if len(self.bias) != len(self.centres):
            raise ValueError(f"{len(self.bias)} bias voltages for {len(self.centres)} electrodes")
        return tuple(float(v) for v in self.bias)

    def replace(self, **changes) -> Electrodes:
        """A copy with some fields changed."""
        from dataclasses import replace

        return replace(self, **changes)


def sector_moments(r1: float, r2: float, phi_a: float, phi_b: float) -> dict[str, float]:
    """Area moments of the annular sector ``r1 <= rho <= r2``, ``phi_a <= phi <= phi_b``.

    Parameters
    ----------
    r1, r2 : float
        Inner and outer radius of the sector [m].
    phi_a, phi_b : float
        Start and end azimuth about E1, from E2 towards E3 [rad].

    Returns
    -------
    dict
        ``A = int dA``, ``X2 = int X2 dA``, ``X3``, ``X2X2 = int X2^2 dA``, ``X3X3``, ``X2X3``
        [m^2, m^3, m^4] with ``X2 = rho cos(phi)``, ``X3 = rho sin(phi)``.
    """
    a2, a3, a4 = (r2**2 - r1**2) / 2.0, (r2**3 - r1**3) / 3.0, (r2**4 - r1**4) / 4.0
    d = phi_b - phi_a
    s2 = math.sin(2 * phi_b) - math.sin(2 * phi_a)
    return {
        "A": a2 * d,
        "X2": a3 * (math.sin(phi_b) - math.sin(phi_a)),
        "X3": a3 * (math.cos(phi_a) - math.cos(phi_b)),
        "X2X2": a4 * (d / 2.0 + s2 / 4.0),
        "X3X3": a4 * (d / 2.0 - s2 / 4.0),
        "X2X3": a4 * (math.sin(phi_b) ** 2 - math.sin(phi_a) ** 2) / 2.0,
    }


def facing_extent(electrodes: Electrodes, design: Design | None = None
                  ) -> tuple[float, float, float]:
    """The radii and fill factor of the electrodes' facing area under the rotor.

    Parameters
    ----------
    electrodes : Electrodes
        Electrode geometry.
    design : Design, optional
        Supplies the rotor's attachment radius R and outer radius Ro (the electrodes' radii
        default to them and are clipped to ``[R, Ro]``) and its fill factor. Needed when the
        electrode radii are not given.

    Returns
    -------
    r1, r2 : float
        Inner and outer radius of the facing annulus [m].
    fill : float
        Areal fill factor of the facing rotor surface [1]: the electrodes' own if given, else
        the design's, else 1.
    """
    e = electrodes
    r1, r2 = e.inner_radius, e.outer_radius
    fill = e.fill_factor
    if design is not None:
        R = design.attach_radius
        Ro = design.rotor_outer_radius
        if Ro is None and (r2 is None):
            raise ValueError("electrode outer_radius is required for a rotor given by mass "
                             "properties")
        r1 = R if r1 is None else max(r1, R)
        r2 = Ro if r2 is None else (min(r2, Ro) if Ro is not None else r2)
        fill = design.rotor_fill_factor if fill is None else fill
    if r1 is None or r2 is None:
        raise ValueError("electrode radii are required without a design")
    if not (math.isfinite(r1) and math.isfinite(r2)) or r1 < 0.0 or r2 <= r1:
        raise ValueError(f"electrode radii must satisfy 0 <= inner < outer (under the rotor), "
                         f"got {r1!r}, {r2!r}")
    return float(r1), float(r2), 1.0 if fill is None else float(fill)


def electrostatic_stiffness(electrodes: Electrodes, design: Design | None = None) -> dict:
    """Negative stiffness of biased parallel-plate electrodes under the rotor (module docstring).

    Parameters
    ----------
    electrodes : Electrodes
        Gap, bias, geometry.
    design : Design, optional
        Supplies the rotor's radii (default electrode extent and clipping), its fill factor and
        the tethers' static bounce stiffness (for the static sag and pull-in figures). Needed
        when the electrode radii or the fill factor are not given.

    Returns
    -------
    dict
        ``K6`` (6, 6): stiffness on the rotor dofs (x1, x2, x3, theta1, theta2, theta3)
        [N/m, N, N m/rad]; ``K4`` (4, 4): the same on the ROM coordinates (theta1, theta2, theta3,
        x1); ``k_bounce`` [N/m], ``k_tilt`` (theta2, theta3) [N m/rad], ``k_tilt23`` [N m/rad],
        ``k_drive`` (0); ``force`` (static attraction along -E1 [N]), ``moment`` (static torques
        about E2, E3 [N m]); ``area`` (effective facing area [m^2]); when ``design`` is given
        ``static_sag`` (force / static bounce stiffness of the tethers [m]) and
        ``pull_in_voltage`` (uniform bias at which the bounce stiffness of a parallel plate on the
        tether spring collapses, ``sqrt(8 k g0^3 / (27 eps A))`` [V], taking ``g0`` as the rest
        gap); ``assumptions`` (text).
    """
    e = electrodes
    r1, r2, fill = facing_extent(e, design)
    c = {k: 0.0 for k in ("A", "X2", "X3", "X2X2", "X3X3", "X2X3")}  # sum of eps V^2 phi int
    area = 0.0
    for phi, V in zip(e.centres, e.voltages):
        m = sector_moments(r1, r2, phi - e.span / 2.0, phi + e.span / 2.0)
        w = e.permittivity * V * V * fill
        for k in c:
            c[k] += w * m[k]
        area += fill * m["A"]
    g3 = e.gap**3
    # n = (1, 0, 0, 0, X3, -X2) on dofs (x1, x2, x3, theta1, theta2, theta3)
    K6 = np.zeros((6, 6))
    K6[0, 0] = -c["A"] / g3
    K6[0, 4] = K6[4, 0] = -c["X3"] / g3
    K6[0, 5] = K6[5, 0] = c["X2"] / g3
    K6[4, 4] = -c["X3X3"] / g3
    K6[5, 5] = -c["X2X2"] / g3
    K6[4, 5] = K6[5, 4] = c["X2X3"] / g3
    idx = [3, 4, 5, 0]
    K4 = K6[np.ix_(idx, idx)]
    g2 = e.gap**2
    out = {
        "K6": K6, "K4": K4, "k_bounce": K6[0, 0], "k_tilt": (K6[4, 4], K6[5, 5]),
        "k_tilt23": K6[4, 5], "k_drive": 0.0,
        "force": c["A"] / (2.0 * g2),
        "moment": (-c["X3"] / (2.0 * g2), c["X2"] / (2.0 * g2)),
        "area": area, "radii": (r1, r2), "fill_factor": fill,
        "assumptions": ("parallel plates, no fringing, grounded rigid flat rotor, small motion "
                        "about the operating gap, facing area times the rotor fill factor, "
                        "DC bias"),
    }
    if design is not None:
        from .modes import family

        k_mech = family(design, "bounce").static_stiffness()
        out["static_sag"] = out["force"] / k_mech
        out["pull_in_voltage"] = math.sqrt(8.0 * k_mech * g3 / (27.0 * e.permittivity * area)) \
            if area > 0.0 else math.inf
    return out


def _arc_integrals(k: np.ndarray, phi_a: float, phi_b: float) -> tuple[np.ndarray, np.ndarray]:
    """``int cos(k phi) dphi`` and ``int sin(k phi) dphi`` over ``[phi_a, phi_b]`` [rad], for
    integer arrays ``k`` (``k = 0`` included)."""
    k = np.asarray(k, dtype=float)
    nz = k != 0.0
    safe = np.where(nz, k, 1.0)
    c = np.where(nz, (np.sin(k * phi_b) - np.sin(k * phi_a)) / safe, phi_b - phi_a)
    s = np.where(nz, (np.cos(k * phi_a) - np.cos(k * phi_b)) / safe, 0.0)
    return c, s


def angular_products(n: Sequence[int], parity_n: str, m: Sequence[int], parity_m: str,
                     phi_a: float, phi_b: float) -> np.ndarray:
    """Exact ``int f_n(phi) g_m(phi) dphi`` over ``[phi_a, phi_b]`` for all pairs of harmonics.

    Parameters
    ----------
    n, m : sequence of int
        Circumferential harmonics (non-negative).
    parity_n, parity_m : str
        ``"cos"`` or ``"sin"``: ``f_n = cos(n phi)`` or ``sin(n phi)``, likewise ``g_m``.
    phi_a, phi_b : float
        Start and end azimuth about E1, from E2 towards E3 [rad].

    Returns
    -------
    ndarray, shape (len(n), len(m))
        The integrals [rad], from the products' sum and difference harmonics.
    """
    for p in (parity_n, parity_m):
        if p not in ("cos", "sin"):
            raise ValueError(f"parity must be 'cos' or 'sin', got {p!r}")
    n = np.asarray(n, dtype=float)[:, None]
    m = np.asarray(m, dtype=float)[None, :]
    c_minus, s_minus = _arc_integrals(n - m, phi_a, phi_b)
    c_plus, s_plus = _arc_integrals(n + m, phi_a, phi_b)
    if parity_n == parity_m:
        sign = 1.0 if parity_n == "cos" else -1.0  # cos cos = (c- + c+)/2, sin sin = (c- - c+)/2
        return 0.5 * (c_minus + sign * c_plus)
    if parity_n == "sin":  # sin(n) cos(m) = (sin((n + m)) + sin((n - m))) / 2
        return 0.5 * (s_plus + s_minus)
    return 0.5 * (s_plus - s_minus)  # cos(n) sin(m)


def modal_electrostatic_stiffness(electrodes: Electrodes, mode: ElasticModalMode,
                                  other: ElasticModalMode | None = None) -> float:
    """The electrodes' stiffness on a mode of the elastic (plate) rotor.

    The parallel-plate stiffness of the module docstring with the gap change ``w(r, theta)`` of
    the plate's deflection instead of the rigid rotor's ``n . q``:

        k = -sum_k eps V_k^2 phi_f / g0^3 int_k w_a w_b dA,

    over each electrode ``k`` (radii clipped to the rotor annulus ``[R, Ro]``, area reduced by
    the fill factor ``phi_f``). With ``w = sum_n W_n(r) f_n(theta)`` (``f_n`` the family's
    ``cos(n theta)`` or ``sin(n theta)``) the integral is ``sum_nm A_nm Q_nm``: the angular
    products ``A_nm = int f_n g_m dtheta`` over the electrode's span in closed form
    (:func:`angular_products`; the electrodes couple the family's harmonics) and the radial
    ``Q_nm = int W_n W'_m r dr`` by Gauss-Legendre quadrature, exact for the polynomial radial
    basis. For the rigid shapes ``w = x1`` and ``w = theta2 X3`` it is the ``K6`` entry of
    :func:`electrostatic_stiffness`. ``omega^2 + k / M`` (``M`` the mode's modal mass) is the
    first-order (Rayleigh) frequency of the biased device: the mode shape is stationary.

    Parameters
    ----------
    electrodes : Electrodes
        Gap, bias, geometry.
    mode : ElasticModalMode
        A mode of :mod:`reduced_order.physics.elastic_modes` (its design gives the rotor radii
        and fill factor), normalised to unit rotor motion (tilt: 1 rad, bounce: 1 m).
    other : ElasticModalMode, optional
        A second mode of the same design: the bilinear (cross) stiffness ``-... int w_a w_b dA``;
        default ``mode`` itself.

    Returns
    -------
    float
        The (negative) stiffness per unit rotor motion squared: N m/rad for a tilt, N/m for the
        bounce (N/rad between a tilt and the bounce).
    """
    from .annular_plate import radial_basis

    other = mode if other is None else other
    r1, r2, fill = facing_extent(electrodes, mode.rotor.design)
    x, wx = np.polynomial.legendre.leggauss((mode.rotor.N + other.rotor.N) // 2 + 1)
    rg, wg = 0.5 * (r2 + r1) + 0.5 * (r2 - r1) * x, 0.5 * (r2 - r1) * wx

    def harmonics(m: ElasticModalMode) -> np.ndarray:  # W_n at the Gauss radii, (H, n_gauss)
        p, _, _ = radial_basis(m.rotor.plate, m.rotor.N, rg)
        return m.mode.coefficients @ p

    Q = (harmonics(mode) * (wg * rg)) @ harmonics(other).T
    A = np.zeros_like(Q)
    for phi, V in zip(electrodes.centres, electrodes.voltages):
        if V != 0.0:
            A += V * V * angular_products(mode.rotor.harmonics, mode.rotor.parity,
                                          other.rotor.harmonics, other.rotor.parity,
                                          phi - electrodes.span / 2.0, phi + electrodes.span / 2.0)
    return float(-electrodes.permittivity * fill / electrodes.gap**3 * np.sum(A * Q))


def quadrant_biases(common: float, differential: Sequence[float] = (0.0, 0.0, 0.0, 0.0)
                    ) -> tuple[float, ...]:
    """Per-electrode voltages ``common + differential_k`` for the four quadrant pads [V]."""
    return tuple(common + float(d) for d in differential)
