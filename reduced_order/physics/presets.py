"""Named designs: Table 1 tethers with a rotor fitted to the paper's frequencies.

The paper gives no rotor mass or inertia. Because a family's rotor equation is linear in the
rotor inertia, the inertia that puts a first mode at a target frequency is exact and closed-form
(:meth:`reduced_order.physics.modes.Family.inertia_for_frequency`); the annulus follows from it:

* ``paper``: the bounce target (25.200 kHz) fixes the rotor mass m and the drive target
  (14.700 kHz) fixes J1; ``J1 = m (Ro^2 + R^2) / 2`` gives Ro and ``m = phi rho h pi (Ro^2 - R^2)``
  the fill factor phi (Ro ~ 347.4 um, phi ~ 0.388). Tilt is then a prediction (16.25 kHz).
* ``solid-annulus``: phi = 1 and the drive target fixes Ro through
  ``J1 = rho h pi (Ro^4 - R^4) / 2`` (Ro ~ 299.45 um); tilt 16.25 kHz and bounce 22.98 kHz are
  predictions.
"""

from __future__ import annotations

import math
from functools import cache

from .design import Design

__all__ = ["PRESETS", "PAPER_TARGETS_HZ", "MEASURED_HZ", "preset"]

#: the paper's computed first drive, tilt, bounce frequencies [Hz]
PAPER_TARGETS_HZ = {"drive": 14.7e3, "tilt": 16.3e3, "bounce": 25.2e3}
#: the measured device (ref. [12] of the paper) [Hz]: lower, from electrostatic softening
MEASURED_HZ = {"drive": 13.7e3, "tilt": 15.0e3, "bounce": 17.4e3}
PRESETS = ("paper", "solid-annulus")


@cache
def preset(name: str = "paper") -> Design:
    """The named design, with its rotor fitted (computed, not typed in).

    Parameters
    ----------
    name : {"paper", "solid-annulus"}

    Returns
    -------
    Design
        Table 1 tethers and the fitted annular rotor, Q factors 1000.
    """
    # the modal solver loads scipy: imported here, so that the preset names (the CLI's choices)
    # cost nothing to import
    from .modes import family

    table1 = Design(rotor_outer_radius=1e-3)  # placeholder rotor: the tether families only
    R, h, rho = table1.attach_radius, table1.thickness, table1.density
    J1 = family(table1, "drive").inertia_for_frequency(PAPER_TARGETS_HZ["drive"])
    if name == "paper":
        m = family(table1, "bounce").inertia_for_frequency(PAPER_TARGETS_HZ["bounce"])
        Ro = math.sqrt(2.0 * J1 / m - R**2)
        fill = m / (rho * h * math.pi * (Ro**2 - R**2))
        return table1.replace(rotor_outer_radius=Ro, rotor_fill_factor=fill)
    if name == "solid-annulus":
        Ro = (2.0 * J1 / (rho * h * math.pi) + R**4) ** 0.25
        return table1.replace(rotor_outer_radius=Ro, rotor_fill_factor=1.0)
    raise ValueError(f"preset must be one of {', '.join(PRESETS)}; got {name!r}")
