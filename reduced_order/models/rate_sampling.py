"""How the rate samples of a host become the die's motion over a communication step.

A system simulator samples the die's angular rate from a smooth motion at its own step and holds
each sample over the step. The plant sees that motion through two terms: the Coriolis (and
centrifugal) terms, which need the rate ``W``, and the inertial torque ``-b W'`` of the die's
angular acceleration. :class:`RateSampling` turns the samples into both, per step ``h``:

* **smooth** (the default): the samples are those of a smooth motion. The Coriolis terms use the
  held sample ``W_k``; the angular acceleration over the step is the constant
  ``(W_k - W_{k-1}) / h`` (the change from the previous communication point over the current
  step), so a change between two samples is no impulse. Before the first step there is no
  previous sample: no acceleration. With the input's time derivative ``W'_k`` from the host
  (FMI ``fmi2SetRealInputDerivatives``, order 1) the rate is linear over the step,
  ``W(t_k + s) = W_k + W'_k s``, for both terms, and the acceleration is ``W'_k``.
* **kick** (``rate_step_kick``): a change of the samples is a true step of the die's rate
  (zero-order hold): the rate is ``W_k`` over the step and the change ``W_k - W_{k-1}`` at the
  step boundary is an impulse of angular acceleration, which makes the modal velocities jump
  (exact for a zero-order-hold rate). Input derivatives are not used.

A held input lags a smooth one by about ``h / 2`` (a 50 Hz sine sampled at 1 ms: 0.155 rad/s
per rad/s); that is the host's sampling, not the sensor's error, and input derivatives remove it.

The previous sample is the only memory (:meth:`RateSampling.state`,
:meth:`RateSampling.restore`; :meth:`RateSampling.undo` takes back a rejected step).

Standard library only (vendored into the FMUs).
"""

from __future__ import annotations

import math
from typing import NamedTuple

__all__ = ["RateSampling", "StepMotion"]

Rates = tuple[float, float, float]
_ZERO: Rates = (0.0, 0.0, 0.0)


class StepMotion(NamedTuple):
    """The die's motion over one communication step, as the plant uses it (a named tuple: one
    is made per step).

    Attributes
    ----------
    rates : tuple of 3 floats
        Rate at the start of the step ``W_k`` [rad/s].
    ramp : tuple of 3 floats
        Slope of the rate over the step [rad/s^2]: ``W(t_k + s) = rates + ramp s`` in the
        Coriolis terms (non-zero only with input derivatives).
    acceleration : tuple of 3 floats
        Constant angular acceleration of the die over the step [rad/s^2] (its inertial torque).
    jump : tuple of 3 floats
        Rate step at the start of the step [rad/s], an impulse of angular acceleration
        (non-zero only in kick mode).
    """

    rates: Rates
    ramp: Rates = _ZERO
    acceleration: Rates = _ZERO
    jump: Rates = _ZERO

    def mean_rates(self, h: float) -> Rates:
        """The rate averaged over the step (its value at mid-step) [rad/s].

        Parameters
        ----------
        h : float
            Step [s].
        """
        r, d = self.rates, self.ramp
        return (r[0] + 0.5 * h * d[0], r[1] + 0.5 * h * d[1], r[2] + 0.5 * h * d[2])


class RateSampling:
    """The rule that turns held rate samples (and optional derivatives) into step motions.

    Parameters
    ----------
    kick : bool
        ``rate_step_kick``: a change of the samples is a true rate step (an impulse of angular
        acceleration); default false: the samples are those of a smooth motion.
    """

    def __init__(self, kick: bool = False) -> None:
        self.kick = bool(kick)
        self.rates_before: Rates | None = None
        self._saved: Rates | None = None
        self._held = StepMotion(_ZERO)  # the motion of a step whose sample did not change

    def step(self, rates: Rates, h: float, derivatives: Rates | None = None) -> StepMotion:
        """The motion over a step from the sample ``rates`` held over ``h``.

        Parameters
        ----------
        rates : tuple of 3 floats
            The rate sample at the start of the step [rad/s].
        h : float
            Step [s], > 0.
        derivatives : tuple of 3 floats, optional
            The host's time derivative of the rate at the start of the step [rad/s^2]
            (ignored in kick mode).

        Returns
        -------
        StepMotion
        """
        before = self._saved = self.rates_before
        self.rates_before = rates
        if not self.kick and derivatives is not None and any(derivatives):
            return StepMotion(rates, derivatives, derivatives)
        if before is None or rates == before:
            if self._held.rates != rates:
                self._held = StepMotion(rates)
            return self._held
        change = (rates[0] - before[0], rates[1] - before[1], rates[2] - before[2])
        if self.kick:
            return StepMotion(rates, _ZERO, _ZERO, change)
        return StepMotion(rates, _ZERO, (change[0] / h, change[1] / h, change[2] / h), _ZERO)

    def undo(self) -> None:
        """Take back the last :meth:`step` (a rejected step)."""
        self.rates_before = self._saved

    def state(self) -> list[float] | None:
        """The previous sample (None before the first step), JSON-able."""
        return None if self.rates_before is None else list(self.rates_before)

    def restore(self, state: list[float] | None) -> None:
        """Restore a :meth:`state`; ``ValueError`` (and no change) if it is not one.

        Parameters
        ----------
        state : list of 3 floats or None
            From :meth:`state`.
        """
        if state is not None:
            if not (isinstance(state, (list, tuple)) and len(state) == 3
                    and all(type(v) in (int, float) and math.isfinite(v) for v in state)):
                raise ValueError("the previous rate sample must be null or three finite rates")
            state = tuple(float(v) for v in state)
        self.rates_before = state
