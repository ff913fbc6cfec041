"""The plant's communication step: what MemsGyro.fmu and the in-process plant both run.

One :meth:`Plant.advance` is one communication step of the reduced-order gyroscope with the
inputs and rates held by the host:

1. the rate samples become the die's motion over the step
   (:class:`~reduced_order.models.rate_sampling.RateSampling`): with ``rate_step_kick`` a change
   of the samples is an impulse that makes the modal velocities jump by ``-M^-1 b dW``
   (:meth:`~reduced_order.models.modal_model.ModalModel.angular_acceleration_input`); by default
   (a smooth motion) the die's angular acceleration adds the inertial torques ``-b W'`` to the
   held torques, and with input derivatives the Coriolis terms use the rate's mean over the step;
2. the exact zero-order-hold map (:class:`~reduced_order.models.stepper.ExactStepper`), or with
   the geometric nonlinearity the Lawson-Gauss collocation
   (:class:`~reduced_order.models.nonlinear_stepper.NonlinearStepper`);
3. with noise, the exact Brownian increment of the step
   (:class:`~reduced_order.models.noise.ThermalNoise`).

The plant works in place on a buffer of layout :data:`~reduced_order.models.stepper.BUFFER`
(states, held inputs, rates): MemsGyro.fmu hands it a view of its Real variables, the in-process
plant its own array. What else a step depends on (the stepper's decision state, the previous
rate sample, the noise stream) is :meth:`Plant.state`; :meth:`Plant.undo` takes a step back
(the buffer is its owner's to restore).

numpy and scipy only (vendored into MemsGyro.fmu).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..constants import ROOM_TEMPERATURE
from .geometric_nonlinearity import GeometricNonlinearity
from .modal_model import ModalModel
from .noise import ThermalNoise
from .nonlinear_stepper import NonlinearStepper
from .rate_sampling import RateSampling
from .stepper import BUFFER, STATE_POSITIONS, ExactStepper

__all__ = ["Plant", "BUFFER_INDEX"]

#: position of each named value in the buffer (:data:`~reduced_order.models.stepper.BUFFER`)
BUFFER_INDEX = {name: i for i, name in enumerate(BUFFER)}
_STATES = list(STATE_POSITIONS)  # buffer slots of the ModalModel states
_VELOCITIES = _STATES[4:]  # buffer slots of the modal velocities
_RATES = slice(BUFFER_INDEX["rate_1"], BUFFER_INDEX["rate_3"] + 1)
_TORQUES = slice(BUFFER_INDEX["torque_1"], BUFFER_INDEX["torque_3"] + 1)
_STATE_KEYS = {"stepper", "noise", "rates_before"}


class Plant:
    """The reduced-order gyroscope stepped one communication step at a time.

    Parameters
    ----------
    model : ModalModel
        The modal equations (symmetric or imperfect device).
    nonlinearity : GeometricNonlinearity, optional
        The tethers' stretching terms (default: the linear model).
    rate_step_kick : bool
        A change of the rate samples is a true rate step (default: samples of a smooth motion).
    noise_seed : int, optional
        Seed of the Brownian forces of the damping (default: no noise).
    temperature : float
        Temperature of the Brownian forces [K].
    buffer : ndarray, shape (16,), optional
        The buffer to step in place (default: a new zero array), layout
        :data:`~reduced_order.models.stepper.BUFFER`, SI units.
    """

    def __init__(self, model: ModalModel, nonlinearity: GeometricNonlinearity | None = None, *,
                 rate_step_kick: bool = False, noise_seed: int | None = None,
                 temperature: float = ROOM_TEMPERATURE, buffer: np.ndarray | None = None
                 ) -> None:
        self.model = model
        self.buffer = np.zeros(len(BUFFER)) if buffer is None else buffer
        self._stepper = ExactStepper(model)
        self._nonlinear = (None if nonlinearity is None
                           else NonlinearStepper(model, nonlinearity))
        self._sampling = RateSampling(rate_step_kick)
        self._noise = (None if noise_seed is None
                       else ThermalNoise(model, temperature, noise_seed))
        self._jump = model.angular_acceleration_input()[4:]  # velocity jump per unit rate step
        self._inertial_torque = -np.asarray(model.inertial_participation, dtype=float)
        self._held = np.zeros(6)  # the host's torque_1..3 and rate_1..3 over a step
        self._decision = self._stepper.decision_snapshot()

    @property
    def noisy(self) -> bool:
        """True when the Brownian forces are on."""
        return self._noise is not None

    def advance(self, h: float, rate_derivatives: tuple[float, float, float] | None = None
                ) -> None:
        """One communication step of ``h`` [s], in place on :attr:`buffer`.

        Parameters
        ----------
        h : float
            Step [s], > 0.
        rate_derivatives : tuple of 3 floats, optional
            The host's time derivatives of the rate inputs at the start of the step [rad/s^2].
        """
        self._decision = self._stepper.decision_snapshot()
        buf = self.buffer
        motion = self._sampling.step(tuple(buf[_RATES].tolist()), h, rate_derivatives)
        if any(motion.jump):  # the impulse of a true rate step
            buf[_VELOCITIES] += self._jump @ motion.jump
        smooth = any(motion.acceleration)
        if smooth:  # the inertial torques and the mean rate over the step, then the host's
            self._held[:3], self._held[3:] = buf[_TORQUES], buf[_RATES]
            buf[_TORQUES] += self._inertial_torque * motion.acceleration
            buf[_RATES] = motion.mean_rates(h)
        if self._nonlinear is None:
            self._stepper.advance(buf, h)
        else:
            self._nonlinear.advance(buf, h)
        if self._noise is not None:  # the Brownian increment of the step
            buf[_STATES] += self._noise.increment(h, tuple(buf[_RATES].tolist()))
        if smooth:
            buf[_TORQUES], buf[_RATES] = self._held[:3], self._held[3:]

    def undo(self) -> None:
        """Take back the last :meth:`advance` (a rejected step), except the buffer."""
        self._stepper.restore_decision_snapshot(self._decision)
        self._sampling.undo()
        if self._noise is not None:
            self._noise.undo()

    def state(self) -> dict[str, Any]:
        """What a step depends on besides the buffer, JSON-able: which step sizes the stepper
        expands about anchors, the previous rate sample and where the noise stream is."""
        return {"stepper": self._stepper.decision_state(),
                "noise": None if self._noise is None else self._noise.state(),
                "rates_before": self._sampling.state()}

    def restore(self, state: Mapping[str, Any]) -> None:
        """Restore a :meth:`state`; ``ValueError`` if it does not fit this plant.

        Parameters
        ----------
        state : mapping
            From :meth:`state`.
        """
        if set(state) != _STATE_KEYS or (state["noise"] is None) != (self._noise is None):
            raise ValueError("the FMU state does not match this instance's noise setting")
        RateSampling().restore(state["rates_before"])  # validates before anything changes
        self._stepper.restore_decision_state(state["stepper"])
        self._sampling.restore(state["rates_before"])
        if self._noise is not None:
            self._noise.restore(state["noise"])
