"""1/f (flicker) noise of the sense readout as a sum of Gauss–Markov processes.

The demodulated sense channels of a readout with the flicker corner ``f_c`` carry, besides the
white readout noise, a noise of two-sided density ``p^2 f_c / f`` (one-sided ``2 p^2 f_c / f``;
``p`` the white pickoff density, one-sided at the carrier). It is the sum of first-order
processes ``x_k' = -w_k x_k + b_k w`` (unit white ``w``), one per decade from
:data:`FLICKER_BAND_HZ` [0] to ``100 f_c`` (at most :data:`FLICKER_BAND_HZ` [1]), with
``b_k^2 = 4 p^2 f_c ln(10) w_k``: for corners a factor ``r`` apart
``sum_k b_k^2 / (w_k^2 + w^2) ~ (b_k^2 / (w_k ln r)) pi / (2 w) = p^2 f_c / f`` within 0.27 dB
(the ripple of one corner per decade).
Above the highest corner, where the white readout is a hundred times larger, the sum falls off
as ``1/f^2``; below the lowest it levels off (Allan deviation flat up to about 1e4 s).

:class:`FlickerNoise` steps the processes exactly for any step (each is an Ornstein–Uhlenbeck
process) from a seeded :class:`~reduced_order.models.random_stream.NormalStream`: the sense
electronics FMU adds them to its demodulated channels. numpy only (vendored into the FMUs).
"""

from __future__ import annotations

import math

import numpy as np

from .random_stream import NormalStream

__all__ = ["FLICKER_BAND_HZ", "flicker_poles", "flicker_gains", "FlickerNoise"]

#: lowest and highest corner [Hz] of the flicker processes (the highest also at most 100 f_c)
FLICKER_BAND_HZ = (1e-5, 1e3)


def flicker_poles(corner_hz: float) -> np.ndarray:
    """Corner circular frequencies ``w_k`` [rad/s] of the processes, one per decade.

    Parameters
    ----------
    corner_hz : float
        Flicker corner ``f_c`` [Hz], > 0.

    Returns
    -------
    ndarray
        ``2 pi 10^k`` from :data:`FLICKER_BAND_HZ` [0] up to ``min(100 f_c, FLICKER_BAND_HZ[1])``.
    """
    lo = math.log10(FLICKER_BAND_HZ[0])
    hi = math.log10(min(FLICKER_BAND_HZ[1], 100.0 * float(corner_hz)))
    return 2.0 * math.pi * 10.0 ** np.arange(lo, max(hi, lo) + 1e-9)


def flicker_gains(pickoff_noise: float, corner_hz: float, poles: np.ndarray) -> np.ndarray:
    """Noise gains ``b_k = sqrt(4 p^2 f_c ln(10) w_k)`` of the processes.

    Parameters
    ----------
    pickoff_noise : float
        White readout density p [rad/sqrt(Hz)], one-sided at the carrier.
    corner_hz : float
        Flicker corner [Hz].
    poles : ndarray
        :func:`flicker_poles` [rad/s].

    Returns
    -------
    ndarray
        ``b_k`` [rad/sqrt(s)].
    """
    return np.sqrt(4.0 * pickoff_noise ** 2 * corner_hz * math.log(10.0) * np.asarray(poles))


class FlickerNoise(NormalStream):
    """Flicker noise of ``channels`` independent channels, stepped exactly.

    Over a step ``h`` each process becomes ``x e^{-w h} + b sqrt((1 - e^{-2 w h}) / (2 w)) z``.

    Parameters
    ----------
    pickoff_noise : float
        White readout density [rad/sqrt(Hz)].
    corner_hz : float
        Flicker corner [Hz], > 0.
    channels : int
        Number of channels.
    seed : int
        Seed (>= 0).

    Attributes
    ----------
    processes : ndarray, shape (channels, n_poles)
        The processes [rad]; stationary at the start.
    """

    def __init__(self, pickoff_noise: float, corner_hz: float, channels: int, seed: int) -> None:
        self._poles = flicker_poles(corner_hz)
        self._gains = flicker_gains(pickoff_noise, corner_hz, self._poles)
        super().__init__(seed, channels * self._poles.size)
        shape = (channels, self._poles.size)
        stationary = self._gains / np.sqrt(2.0 * self._poles)
        self.processes = stationary * self.draw().reshape(shape)
        self._saved = self.processes.copy()
        self._h = None

    def step(self, h: float) -> np.ndarray:
        """Advance over one step; return the channels' noise at its end (sum of processes).

        Parameters
        ----------
        h : float
            Step [s].
        """
        if h != self._h:
            e = np.exp(-self._poles * h)
            self._decay = e
            self._spread = self._gains * np.sqrt(-np.expm1(-2.0 * self._poles * h)
                                                 / (2.0 * self._poles))
            self._h = h
        np.copyto(self._saved, self.processes)
        self.processes *= self._decay
        self.processes += self._spread * self.draw().reshape(self.processes.shape)
        return self.processes.sum(axis=1)

    def undo(self) -> None:
        """Take back the last :meth:`step`."""
        np.copyto(self.processes, self._saved)
        super().undo()
