"""Rate noise of the sense chain and its Allan deviation (IEEE Std 952 conventions).

**Thermomechanical angle random walk.** The Brownian torque on a tilt mode has the one-sided
PSD ``S_tau = 4 k_B T C_T`` (:mod:`reduced_order.models.noise`). Near the drive frequency ``w``
the torque noise ``n = n_I cos(w t) + n_Q sin(w t)`` has in-phase and quadrature components of
one-sided PSD ``2 S_tau`` each, independent. Through the baseband tilt path
(:func:`reduced_order.models.baseband.sense_baseband`, the exact complex envelope) they reach the
demodulated Coriolis channel ``theta_3_I``; divided by the response of that channel to a rate,
they are a rate-equivalent PSD :func:`thermomechanical_rate_psd` [(rad/s)^2/Hz, one-sided]. At low
frequency it has the closed form

    ``S_W = 2 S_tau |H|^2 / (g a w Re H)^2``,  ``H = 1 / (K_T - M_T w^2 + j w C_T)``,

and the angle random walk (IEEE 952: ``sigma^2(tau) = N^2 / tau``, with a one-sided rate PSD
``S_W = 2 N^2``) is ``N = sqrt(S_tau) |H| / (g a w |Re H|)`` (:func:`thermomechanical_arw`)
[rad/s/sqrt(Hz) = rad/sqrt(s)]: it grows as ``1 / a``, as ``sqrt(T)`` and, off resonance, as
``1 / sqrt(Q_T)``. The demodulator's low-pass filter acts on rate and noise alike and drops out.

**Pickoff noise.** A white readout noise of one-sided density ``S_p = pickoff_noise^2`` on the
sampled tilt angle reaches the Coriolis channel as ``2 S_p`` and the rate estimate as
``2 S_p / SF^2`` (``SF = Re S``, the scale factor the estimate divides by): ``N_p = sqrt(S_p) /
|SF|`` (:func:`pickoff_arw`). Independent sources add in power: ``N^2 = N_th^2 + N_p^2``.

**Allan deviation** of a sampled rate (overlapping, NIST SP 1065 eq. 11, :func:`allan_deviation`)
and its
read-off: ``N`` from the ``tau^-1/2`` part (:func:`angle_random_walk`), the bias instability
``B = sigma_min / 0.664`` (:func:`bias_instability`), with ``sigma_min`` the *minimum* of the
Allan deviation over ``tau``: the flicker floor, where the ``tau^-1/2`` slope of the white noise
has levelled off. An Allan deviation that still falls at its longest ``tau`` gives an upper bound,
not a bias instability: a simulated one is read only from a record at least
:data:`BIAS_RECORD_FACTOR` times the ``tau`` of the predicted minimum long
(:func:`simulated_bias_instability`). Reported in degrees per root hour and degrees per hour
(:func:`deg_per_root_hour`, :func:`deg_per_hour`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..constants import DRIVE_AMPLITUDE, ROOM_TEMPERATURE
from ..models.baseband import carrier_frequency, coriolis_response, sense_baseband
from ..models.modal_model import ModalModel
from ..models.noise import thermomechanical_force_psd

__all__ = ["thermomechanical_rate_psd", "thermomechanical_arw", "pickoff_arw", "allan_deviation",
           "angle_random_walk", "bias_instability", "simulated_bias_instability",
           "BIAS_RECORD_FACTOR", "deg_per_root_hour", "deg_per_hour"]

#: ratio of the flat (flicker) Allan deviation to the bias instability (IEEE Std 952)
FLICKER_FLOOR = 0.664
#: shortest record, in units of the averaging time of the Allan minimum, from which a simulated
#: Allan deviation is read for the bias instability (the read-off runs up to a tenth of a record)
BIAS_RECORD_FACTOR = 10.0


def thermomechanical_rate_psd(model: ModalModel, frequencies_hz: Sequence[float],
                              drive_amplitude: float = DRIVE_AMPLITUDE,
                              temperature: float = ROOM_TEMPERATURE,
                              carrier: float | None = None) -> np.ndarray:
    """Rate-equivalent PSD of the Brownian tilt torques in the open-loop rate estimates.

    Parameters
    ----------
    model : ModalModel
        The device's four-mode model (a coupled tilt damping is taken into account).
    frequencies_hz : sequence of float
        Baseband frequencies [Hz] (0 = the white level).
    drive_amplitude : float
        Drive amplitude a [rad].
    temperature : float
        Temperature [K].
    carrier : float, optional
        Drive circular frequency [rad/s] (default: the drive natural frequency).

    Returns
    -------
    ndarray, shape (n, 2)
        One-sided PSD [(rad/s)^2/Hz] of ``rate_2_est`` (from ``theta_3_I``) and ``rate_3_est``
        (from ``theta_2_I``).
    """
    sys = sense_baseband(model, drive_amplitude, carrier, with_torque=True)
    outputs = list(sys.output_labels)
    inputs = list(sys.input_labels)
    s_tau = thermomechanical_force_psd(model, temperature)[1:3, 1:3]
    channels = (("theta_3_I", "rate_2"), ("theta_2_I", "rate_3"))
    out = np.empty((len(frequencies_hz), 2))
    for i, f in enumerate(frequencies_hz):
        G = np.atleast_2d(sys(2j * np.pi * float(f)))
        for j, (channel, rate) in enumerate(channels):
            row = G[outputs.index(channel)]
            noise = 0.0
            for c in ("I", "Q"):  # independent components, each of PSD 2 S_tau
                h = row[[inputs.index(f"torque_2_{c}"), inputs.index(f"torque_3_{c}")]]
                noise += float(np.real(h @ (2.0 * s_tau) @ np.conj(h)))
            out[i, j] = noise / abs(row[inputs.index(rate)]) ** 2
    return out


def thermomechanical_arw(model: ModalModel, drive_amplitude: float = DRIVE_AMPLITUDE,
                         temperature: float = ROOM_TEMPERATURE,
                         carrier: float | None = None) -> float:
    """Closed-form thermomechanical angle random walk of the open-loop rate estimate.

    ``N = sqrt(4 k_B T C_T) |H| / (g a w |Re H|)`` with the tilt mode's ``H`` at the drive
    frequency (see the module docstring; symmetric device).

    Parameters
    ----------
    model : ModalModel
        The device's four-mode model.
    drive_amplitude : float
        Drive amplitude a [rad].
    temperature : float
        Temperature [K].
    carrier : float, optional
        Drive circular frequency w [rad/s] (default: the drive natural frequency).

    Returns
    -------
    float
        N [rad/s/sqrt(Hz) = rad/sqrt(s)]; :func:`deg_per_root_hour` converts.

    Examples
    --------
    >>> from reduced_order import preset, symmetric_modal_model
    >>> n = thermomechanical_arw(symmetric_modal_model(preset("paper")))
    >>> round(deg_per_root_hour(n), 2)  # the paper device at a = 2 mrad, 300 K, Q = 1000
    2.92
    """
    S = coriolis_response(model, drive_amplitude, carrier)  # g a w H
    k = model.coriolis_gain(drive_amplitude, carrier_frequency(model, carrier))
    s_tau = thermomechanical_force_psd(model, temperature)[2, 2]
    return float(np.sqrt(s_tau) * abs(S) / (k * abs(S.real)))


def pickoff_arw(model: ModalModel, pickoff_noise: float,
                drive_amplitude: float = DRIVE_AMPLITUDE, carrier: float | None = None) -> float:
    """Angle random walk of the open-loop rate estimate from the tilt pickoffs' readout noise.

    Parameters
    ----------
    model : ModalModel
        The device's four-mode model.
    pickoff_noise : float
        Input-referred angle noise density of the readout [rad/sqrt(Hz)], white.
    drive_amplitude : float
        Drive amplitude a [rad].
    carrier : float, optional
        Drive circular frequency [rad/s] (default: the drive natural frequency).

    Returns
    -------
    float
        ``N_p = pickoff_noise / |Re S|`` [rad/sqrt(s)] (:func:`coriolis_response` gives ``S``).
    """
    scale_factor = coriolis_response(model, drive_amplitude, carrier).real
    return float(pickoff_noise / abs(scale_factor))


#: the automatic lists of averaging factors ``m`` (``tau = m / sample_rate_hz``) of
#: :func:`allan_deviation`, as functions of the number of phase points
_AVERAGING_FACTORS = {
    "octave": lambda n: 2.0 ** np.arange(int(np.log2(n)) + 1),
    "decade": lambda n: np.array([c * 10.0 ** k for k in range(int(np.log10(n)) + 1)
                                  for c in (1, 2, 4)]),
    "all": lambda n: np.arange(1.0, n + 1),
}


def allan_deviation(rate: np.ndarray, sample_rate_hz: float,
                    taus: str | Sequence[float] = "octave") -> tuple[np.ndarray, np.ndarray]:
    """Overlapping Allan deviation of a sampled rate.

    The rate samples ``y_k`` integrate to the angle ``x_0 = 0``, ``x_{k+1} = x_k + y_k tau_0``
    (``N`` points, ``tau_0 = 1 / sample_rate_hz``; the mean rate is taken out first, which the
    second differences do not see, for precision), and at ``tau = m tau_0``

    ``sigma^2(tau) = sum_{i=0}^{N-2m-1} (x_{i+2m} - 2 x_{i+m} + x_i)^2 / (2 tau^2 (N - 2m))``

    (NIST Special Publication 1065, eq. 11; IEEE Std 952 and 1139). An averaging time with fewer
    than two terms is left out. The averaging times, and the automatic lists, are those of the
    allantools package (``oadev`` with ``data_type="freq"``), which the tests compare with.

    Parameters
    ----------
    rate : ndarray
        Rate samples [rad/s].
    sample_rate_hz : float
        Sampling rate [Hz].
    taus : str or sequence of float
        Averaging times [s] (each rounded to a whole number of samples), or an automatic list:
        ``"octave"`` (``m`` = 1, 2, 4, ...), ``"decade"`` (1, 2, 4, 10, 20, 40, ...) or
        ``"all"``.

    Returns
    -------
    tau : ndarray
        Averaging times [s], ascending.
    adev : ndarray
        Allan deviation [rad/s].

    Raises
    ------
    ValueError
        Unknown ``taus`` keyword, or a rate that is not finite.

    Examples
    --------
    White rate noise of density ``N`` [rad/s/sqrt(Hz)] gives ``sigma(tau) = N / sqrt(tau)``:

    >>> y = np.random.default_rng(0).standard_normal(100_000) * np.sqrt(1000.0)
    >>> tau, adev = allan_deviation(y, 1000.0, taus=[0.1])
    >>> round(float(adev[0] * np.sqrt(tau[0])), 1)
    1.0
    """
    y = np.asarray(rate, dtype=float)
    if not np.all(np.isfinite(y)):
        raise ValueError("the rate samples must be finite")
    fs = float(sample_rate_hz)
    x = np.concatenate([[0.0], np.cumsum(y - y.mean()) / fs])
    n = x.size
    if isinstance(taus, str):
        if taus not in _AVERAGING_FACTORS:
            raise ValueError(f"taus must be a list of averaging times or one of "
                             f"{', '.join(_AVERAGING_FACTORS)}, got {taus!r}")
        m = _AVERAGING_FACTORS[taus](n)
    else:
        m = np.round(np.asarray(taus, dtype=float) * fs)
    m = np.unique(m[(m > 0) & (m < n)]).astype(int)
    m = m[n - 2 * m > 1]
    adev = np.empty(m.size)
    for j, mj in enumerate(m):
        d = x[2 * mj:] - 2.0 * x[mj:n - mj] + x[:n - 2 * mj]
        adev[j] = np.sqrt(np.dot(d, d) / (2.0 * d.size)) * fs / mj
    return m / fs, adev


def angle_random_walk(tau: np.ndarray, adev: np.ndarray,
                      tau_range: tuple[float, float] | None = None) -> float:
    """Angle random walk N read off the ``tau^-1/2`` part of an Allan deviation.

    Parameters
    ----------
    tau, adev : ndarray
        From :func:`allan_deviation` [s], [rad/s].
    tau_range : (float, float), optional
        Averaging times [s] in which white rate noise dominates (default: all).

    Returns
    -------
    float
        N [rad/sqrt(s)]: the geometric mean of ``sigma(tau) sqrt(tau)`` over the range.
    """
    tau, adev = np.asarray(tau, float), np.asarray(adev, float)
    keep = np.ones(tau.shape, bool) if tau_range is None else (
        (tau >= tau_range[0]) & (tau <= tau_range[1]))
    if not np.any(keep):
        raise ValueError(f"no averaging time in {tau_range!r} s")
    return float(np.exp(np.mean(np.log(adev[keep] * np.sqrt(tau[keep])))))


def bias_instability(adev: np.ndarray) -> float:
    """Bias instability ``B = sigma_min / 0.664`` (IEEE Std 952) [rad/s].

    ``sigma_min`` is the smallest value of ``adev``: a bias instability only if the averaging
    times reach the minimum of the Allan deviation (its flicker floor); on the falling
    ``tau^-1/2`` slope of white noise it is an upper bound set by the longest ``tau``.

    Parameters
    ----------
    adev : ndarray
        Allan deviation [rad/s] over averaging times that reach its minimum.

    Returns
    -------
    float
        B [rad/s]; :func:`deg_per_hour` converts.
    """
    return float(np.min(adev) / FLICKER_FLOOR)


def simulated_bias_instability(tau: np.ndarray, adev: np.ndarray, record_s: float,
                               tau_min_s: float) -> tuple[float | None, str | None]:
    """Bias instability of a simulated (or measured) Allan deviation, or why there is none.

    The read-off ``min(adev) / 0.664`` (:func:`bias_instability`) over the averaging times up
    to ``record_s / BIAS_RECORD_FACTOR``, made only if the record is at least
    :data:`BIAS_RECORD_FACTOR` times ``tau_min_s`` long, the averaging time at which the
    predicted Allan deviation has its minimum: a shorter record ends on the white-noise slope.

    Parameters
    ----------
    tau, adev : ndarray
        From :func:`allan_deviation` [s], [rad/s].
    record_s : float
        Length of the record [s].
    tau_min_s : float
        Averaging time of the predicted minimum [s]
        (:func:`reduced_order.analysis.sensor.predicted_bias_instability`).

    Returns
    -------
    bias : float or None
        B [rad/s], or None for a record too short.
    note : str or None
        Why ``bias`` is None (the record against the ``10 tau_min`` it needs), else None.
    """
    need = BIAS_RECORD_FACTOR * float(tau_min_s)
    if not record_s >= need:
        return None, (f"record {record_s:.4g} s shorter than {BIAS_RECORD_FACTOR:g} tau_min = "
                      f"{need:.4g} s (tau_min = {tau_min_s:.4g} s, the averaging time of the "
                      "predicted Allan minimum): the Allan deviation ends on the white-noise "
                      "slope")
    tau = np.asarray(tau, dtype=float)
    read = tau <= record_s / BIAS_RECORD_FACTOR
    return bias_instability(np.asarray(adev, dtype=float)[read]), None


def deg_per_root_hour(arw: float) -> float:
    """An angle random walk in degrees per root hour (x 180/pi x 60).

    Parameters
    ----------
    arw : float
        Angle random walk [rad/sqrt(s)].
    """
    return float(np.degrees(arw) * 60.0)


def deg_per_hour(rate: float) -> float:
    """A rate in degrees per hour (x 180/pi x 3600).

    Parameters
    ----------
    rate : float
        Rate [rad/s].
    """
    return float(np.degrees(rate) * 3600.0)
