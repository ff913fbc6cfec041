"""Rate-table profiles: the die's angular rate about E1, E2, E3 as a function of time.

A :class:`RateProfile` is a sum of components, each acting on one axis (1, 2 or 3):
:class:`Step`, :class:`Ramp` and :class:`Sine`. The co-simulation master samples the profile at
each communication point and holds the value over the step (as a rate table's controller does).

Profiles can also be written as text (command line), components joined by ``+``::

    step:AXIS:T0:AMPLITUDE            e.g. step:2:0.015:1.0
    ramp:AXIS:T0:T1:AMPLITUDE         from 0 at T0 to AMPLITUDE at T1, then held
    sine:AXIS:AMPLITUDE:FREQ_HZ[:T0]  AMPLITUDE sin(2 pi FREQ (t - T0)) for t >= T0

(SI units: s, rad/s, Hz).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

__all__ = ["Step", "Ramp", "Sine", "RateProfile", "parse_profile", "step_pair",
           "angular_vibration"]


def _check_axis(axis: int) -> None:
    if axis not in (1, 2, 3):
        raise ValueError(f"rate axis must be 1, 2 or 3, got {axis!r}")


def _finite(name: str, value: float) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


@dataclass(frozen=True)
class Step:
    """``amplitude`` [rad/s] on ``axis`` from ``t0`` [s] on.

    Parameters
    ----------
    axis : int
        Rate axis 1, 2 or 3 (E1, E2, E3).
    t0 : float
        Time of the step [s].
    amplitude : float
        Rate after the step [rad/s].
    """

    axis: int
    t0: float
    amplitude: float

    def __post_init__(self) -> None:
        _check_axis(self.axis)
        _finite("t0", self.t0)
        _finite("amplitude", self.amplitude)

    def value(self, t: float) -> float:
        """The rate at time ``t`` [s] [rad/s].

        Parameters
        ----------
        t : float
            Time [s].
        """
        return self.amplitude if t >= self.t0 else 0.0

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Times where the rate or its slope jumps [s]."""
        return (self.t0,)

    piecewise_constant = True


@dataclass(frozen=True)
class Ramp:
    """Linear from 0 at ``t0`` to ``amplitude`` [rad/s] at ``t1`` [s], then held.

    Parameters
    ----------
    axis : int
        Rate axis 1, 2 or 3 (E1, E2, E3).
    t0, t1 : float
        Start and end of the ramp [s].
    amplitude : float
        Rate at and after ``t1`` [rad/s].
    """

    axis: int
    t0: float
    t1: float
    amplitude: float

    def __post_init__(self) -> None:
        _check_axis(self.axis)
        if not _finite("t1", self.t1) > _finite("t0", self.t0):
            raise ValueError(f"ramp end t1={self.t1!r} must be after its start t0={self.t0!r}")
        _finite("amplitude", self.amplitude)

    def value(self, t: float) -> float:
        """The rate at time ``t`` [s] [rad/s].

        Parameters
        ----------
        t : float
            Time [s].
        """
        if t <= self.t0:
            return 0.0
        if t >= self.t1:
            return self.amplitude
        return self.amplitude * (t - self.t0) / (self.t1 - self.t0)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Times where the rate or its slope jumps [s]."""
        return (self.t0, self.t1)

    piecewise_constant = False


@dataclass(frozen=True)
class Sine:
    """``amplitude sin(2 pi frequency_hz (t - t0))`` [rad/s] for ``t >= t0``.

    Parameters
    ----------
    axis : int
        Rate axis 1, 2 or 3 (E1, E2, E3).
    amplitude : float
        Rate amplitude [rad/s].
    frequency_hz : float
        Frequency of the rate [Hz].
    t0 : float
        Start time [s].
    """

    axis: int
    amplitude: float
    frequency_hz: float
    t0: float = 0.0

    def __post_init__(self) -> None:
        _check_axis(self.axis)
        _finite("amplitude", self.amplitude)
        if not _finite("frequency_hz", self.frequency_hz) > 0.0:
            raise ValueError(f"sine frequency must be > 0 Hz, got {self.frequency_hz!r}")
        _finite("t0", self.t0)

    def value(self, t: float) -> float:
        """The rate at time ``t`` [s] [rad/s].

        Parameters
        ----------
        t : float
            Time [s].
        """
        if t < self.t0:
            return 0.0
        return self.amplitude * math.sin(2.0 * math.pi * self.frequency_hz * (t - self.t0))

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Times where the rate or its slope jumps [s]."""
        return (self.t0,)

    piecewise_constant = False


Component = Step | Ramp | Sine


class RateProfile:
    """Sum of rate components; ``rates(t)`` gives ``(rate_1, rate_2, rate_3)`` [rad/s].

    Parameters
    ----------
    components : iterable of Step, Ramp, Sine
        The components, summed per axis.
    """

    def __init__(self, components: Iterable[Component] = ()) -> None:
        self.components = tuple(components)
        for c in self.components:
            if not isinstance(c, (Step, Ramp, Sine)):
                raise TypeError(f"not a rate component: {c!r}")
        self._by_axis = tuple(tuple(c for c in self.components if c.axis == a) for a in (1, 2, 3))

    def rates(self, t: float) -> tuple[float, float, float]:
        """Die rates about E1, E2, E3 at time ``t`` [rad/s].

        Parameters
        ----------
        t : float
            Time [s].
        """
        a1, a2, a3 = self._by_axis
        return (sum(c.value(t) for c in a1), sum(c.value(t) for c in a2),
                sum(c.value(t) for c in a3))

    def steps(self) -> list[Step]:
        """The step components, by start time."""
        return sorted((c for c in self.components if isinstance(c, Step)), key=lambda s: s.t0)

    @property
    def piecewise_constant(self) -> bool:
        """True if the profile only has steps (rates change only at breakpoints)."""
        return all(c.piecewise_constant for c in self.components)

    def __add__(self, other: RateProfile) -> RateProfile:
        return RateProfile(self.components + other.components)

    def __repr__(self) -> str:
        return f"RateProfile({list(self.components)!r})"

    def describe(self) -> str:
        """The profile in the text syntax of :func:`parse_profile`."""
        out = []
        for c in self.components:
            if isinstance(c, Step):
                out.append(f"step:{c.axis}:{c.t0:g}:{c.amplitude:g}")
            elif isinstance(c, Ramp):
                out.append(f"ramp:{c.axis}:{c.t0:g}:{c.t1:g}:{c.amplitude:g}")
            else:
                out.append(f"sine:{c.axis}:{c.amplitude:g}:{c.frequency_hz:g}:{c.t0:g}")
        return "+".join(out) or "zero"


def parse_profile(text: str) -> RateProfile:
    """Parse the text syntax of the module docstring (``"zero"`` or ``""`` for no rate).

    Parameters
    ----------
    text : str
        E.g. ``"step:2:0.015:1.0+sine:3:0.5:200"``.

    Returns
    -------
    RateProfile

    >>> parse_profile("step:2:0.015:1.0").rates(0.02)
    (0.0, 1.0, 0.0)
    """
    text = text.strip()
    if text in ("", "zero", "0"):
        return RateProfile()
    comps: list[Component] = []
    for part in text.split("+"):
        fields = part.strip().split(":")
        kind, args = fields[0].lower(), fields[1:]
        try:
            axis = int(args[0])
            vals = [float(a) for a in args[1:]]
            if kind == "step" and len(vals) == 2:
                comps.append(Step(axis, vals[0], vals[1]))
            elif kind == "ramp" and len(vals) == 3:
                comps.append(Ramp(axis, vals[0], vals[1], vals[2]))
            elif kind == "sine" and len(vals) in (2, 3):
                comps.append(Sine(axis, *vals))
            else:
                raise ValueError("wrong number of fields")
        except (IndexError, ValueError) as exc:
            raise ValueError(f"bad rate profile component {part!r} ({exc}); expected "
                             "step:AXIS:T0:AMP, ramp:AXIS:T0:T1:AMP or sine:AXIS:AMP:FREQ[:T0]"
                             ) from None
    return RateProfile(comps)


def step_pair(t_first: float, t_second: float, amplitude: float) -> RateProfile:
    """The demo profile: a step of ``amplitude`` on E2 at ``t_first``, then on E3 at
    ``t_second`` (the E2 rate stays on, so the E3 step's cross-axis output is clean).

    Parameters
    ----------
    t_first, t_second : float
        Times of the two steps [s].
    amplitude : float
        Size of both steps [rad/s].
    """
    return RateProfile([Step(2, t_first, amplitude), Step(3, t_second, amplitude)])


def angular_vibration(axis: int, amplitude: float, frequency_hz: float,
                      t0: float = 0.0) -> RateProfile:
    """Angular vibration of the die about one axis: the rate
    ``amplitude sin(2 pi frequency_hz (t - t0))`` for ``t >= t0``.

    The die's angle oscillates with ``amplitude / (2 pi frequency_hz)`` and its angular
    acceleration with ``2 pi frequency_hz amplitude``; the plant sees the acceleration through
    the steps of its held rate (MemsGyro.fmu's velocity jumps). At the drive frequency this
    excites the tilt mode about the same axis directly (:mod:`system_examples.vibration`).

    Parameters
    ----------
    axis : int
        Vibration axis 1, 2 or 3 (E1, E2, E3).
    amplitude : float
        Rate amplitude [rad/s].
    frequency_hz : float
        Vibration frequency [Hz].
    t0 : float
        Start of the vibration [s] (the rate starts from 0, continuously).

    Returns
    -------
    RateProfile

    >>> angular_vibration(2, 0.01, 1000.0).describe()
    'sine:2:0.01:1000:0'
    """
    return RateProfile([Sine(axis, amplitude, frequency_hz, t0)])
