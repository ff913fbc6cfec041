"""The readout in front of an electronics algorithm: pickoff noise, flicker and the ADC.

What the drive and sense electronics see of the plant's angles, per communication step ``h``:

* with noise, white noise of one-sided density ``pickoff_noise^2`` on every angle input (the
  inputs in rad), sampled at the step: standard deviation ``pickoff_noise / sqrt(2 h)``;
* with a ``flicker_corner`` > 0 (the sense readout) also the 1/f noise of
  :class:`~reduced_order.models.flicker.FlickerNoise` on each demodulated channel, modulated
  onto the drive references (``f_I ref_cos + f_Q ref_sin``, so that the demodulator returns
  ``f_I`` and ``f_Q``);
* with an ``adc_lsb`` > 0, the angle inputs rounded to multiples of it.

:class:`Readout` steps the algorithm with those inputs; the electronics FMUs and the in-process
electronics both run it, so that equal seeds give equal records.

numpy only (vendored into the electronics FMUs).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..constants import PICKOFF_NOISE
from .flicker import FlickerNoise
from .random_stream import NormalStream

__all__ = ["Readout", "FLICKER_SEED_OFFSET"]

#: the flicker stream's seed is the readout's ``noise_seed`` plus this (a stream of its own)
FLICKER_SEED_OFFSET = 2 ** 31


class Readout:
    """An electronics algorithm behind its (optionally noisy) readout.

    Parameters
    ----------
    algorithm : DriveElectronics or SenseElectronics
        The algorithm (:mod:`reduced_order.models.electronics`): ``INTERFACE``, ``state``,
        ``outputs`` and ``step(h, *inputs)``.
    noise_seed : int, optional
        Seed of the readout noise (default: no noise, no ADC).
    pickoff_noise : float
        Pickoff noise density [rad/sqrt(Hz)].
    flicker_corner : float
        1/f corner of the demodulated channels [Hz] (0: no flicker; needs ``ref_cos`` and
        ``ref_sin`` inputs).
    adc_lsb : float
        Quantisation step of the angle inputs [rad] (0: none).
    """

    def __init__(self, algorithm: Any, *, noise_seed: int | None = None,
                 pickoff_noise: float = PICKOFF_NOISE, flicker_corner: float = 0.0,
                 adc_lsb: float = 0.0) -> None:
        self.algorithm = algorithm
        interface = type(algorithm).INTERFACE
        inputs = [s.name for s in interface.inputs]
        self._angles = [i for i, s in enumerate(interface.inputs) if s.unit == "rad"]
        noisy = noise_seed is not None
        self._sigma_density = float(pickoff_noise)
        self._pickoff = NormalStream(noise_seed, len(self._angles)) if noisy else None
        self._flicker = None
        if noisy and flicker_corner > 0.0 and pickoff_noise > 0.0:
            self._references = (inputs.index("ref_cos"), inputs.index("ref_sin"))
            self._flicker = FlickerNoise(pickoff_noise, flicker_corner, 2 * len(self._angles),
                                         noise_seed + FLICKER_SEED_OFFSET)
        self._lsb = float(adc_lsb) if noisy else 0.0
        self._saved = np.empty_like(algorithm.state)

    def step(self, h: float, inputs: Sequence[float]) -> None:
        """One step of ``h`` [s] with ``inputs`` (the algorithm's order, SI units) held.

        Parameters
        ----------
        h : float
            Step [s], > 0.
        inputs : sequence of float
            The algorithm's inputs before the readout.
        """
        np.copyto(self._saved, self.algorithm.state)
        u = list(inputs)
        if self._pickoff is not None:  # white readout noise sampled at 1/h: variance S / (2 h)
            sigma = self._sigma_density / math.sqrt(2.0 * h)
            for i, xi in zip(self._angles, self._pickoff.draw().tolist()):
                u[i] += sigma * xi
        if self._flicker is not None:  # f_I cos + f_Q sin: the demodulator returns f_I, f_Q
            f = self._flicker.step(h).tolist()
            c, s = (u[i] for i in self._references)
            for k, i in enumerate(self._angles):
                u[i] += f[2 * k] * c + f[2 * k + 1] * s
        if self._lsb > 0.0:  # the ADC
            for i in self._angles:
                u[i] = self._lsb * round(u[i] / self._lsb)
        self.algorithm.step(h, *u)

    def undo(self) -> None:
        """Take back the last :meth:`step` (a rejected step): the algorithm's state and the
        noise streams (the outputs are their owner's to restore)."""
        np.copyto(self.algorithm.state, self._saved)
        if self._pickoff is not None:
            self._pickoff.undo()
        if self._flicker is not None:
            self._flicker.undo()

    def state(self) -> dict[str, Any]:
        """Where the noise streams are, JSON-able (the algorithm's state is its own array)."""
        flicker = None
        if self._flicker is not None:  # floats survive JSON exactly (repr round-trips)
            flicker = {"stream": self._flicker.state(),
                       "processes": self._flicker.processes.ravel().tolist()}
        return {"pickoff": None if self._pickoff is None else self._pickoff.state(),
                "flicker": flicker}

    def restore(self, state: Mapping[str, Any]) -> None:
        """Restore a :meth:`state`; ``ValueError`` if it does not fit this readout.

        Parameters
        ----------
        state : mapping
            From :meth:`state`.
        """
        if (set(state) != {"pickoff", "flicker"}
                or (state["pickoff"] is None) != (self._pickoff is None)
                or (state["flicker"] is None) != (self._flicker is None)):
            raise ValueError("the FMU state does not match this instance's noise setting")
        if self._flicker is not None:
            processes = np.asarray(state["flicker"]["processes"], dtype=float)
            if (processes.size != self._flicker.processes.size
                    or not np.all(np.isfinite(processes))):
                raise ValueError("the FMU state's flicker processes do not fit this instance")
            self._flicker.restore(state["flicker"]["stream"])
            self._flicker.processes[...] = processes.reshape(self._flicker.processes.shape)
        if self._pickoff is not None:
            self._pickoff.restore(state["pickoff"])
