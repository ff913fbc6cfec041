"""The summary of a reduced-order model: its signals, poles and sense figures (``gyro-fmu rom``)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import control
import numpy as np

from ..constants import DRIVE_AMPLITUDE
from ..models.statespace import gyro_lti, modal_model
from ..results import Result
from .responses import (
    Model,
    mechanical_scale_factor,
    mode_split_hz,
    rate_vector,
    sense_bandwidth_hz,
    sense_minus_3db_hz,
)

__all__ = ["RomSummary", "rom_summary"]


@dataclass(frozen=True)
class RomSummary(Result):
    """The signals, poles and small-signal sense figures of a reduced-order model.

    Attributes
    ----------
    states, inputs, outputs : tuple of str
        Signal names of the LTI model (:func:`~reduced_order.models.statespace.gyro_lti`).
    rates_rad_s : tuple of float
        The constant die rate of the LTI model [rad/s].
    poles_hz : tuple of complex
        Eigenvalues / 2 pi [Hz], sorted by imaginary part (``[real, imag]`` pairs in
        ``to_dict()``).
    natural_frequencies_hz : tuple of float
        Drive, tilt, tilt, bounce [Hz].
    coupling, coupling_rigid : float
        g from the modal fields and the rigid-rotor J1 + J2 - J3 [kg m^2].
    angular_gain : float
        g / M_T [1].
    drive_amplitude_rad : float
        Drive amplitude of the scale factor [rad].
    scale_factor_rad_per_rad_s, scale_factor_in_phase_rad_per_rad_s : float
        ``|S|`` and ``Re S`` of the mechanical scale factor [rad per rad/s].
    mode_split_hz : float
        Tilt minus drive frequency [Hz].
    bandwidth_hz : float
        Open-loop rate bandwidth (:func:`~.responses.sense_bandwidth_hz`: first frequency at
        which the gain leaves +-3 dB of its DC value; for a peaking response on the rise
        towards the mode-split peak) [Hz]; inf when the response never leaves the band.
    minus_3db_hz : float
        The open-loop response's -3 dB point beyond the split peak
        (:func:`~.responses.sense_minus_3db_hz`, :func:`control.bandwidth`) [Hz].
    """

    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    rates_rad_s: tuple[float, float, float]
    poles_hz: tuple[complex, ...]
    natural_frequencies_hz: tuple[float, ...]
    coupling: float
    coupling_rigid: float
    angular_gain: float
    drive_amplitude_rad: float
    scale_factor_rad_per_rad_s: float
    scale_factor_in_phase_rad_per_rad_s: float
    mode_split_hz: float
    bandwidth_hz: float
    minus_3db_hz: float


def rom_summary(design: Model, rates: Sequence[float] = (0.0, 0.0, 0.0),
                drive_amplitude: float = DRIVE_AMPLITUDE) -> RomSummary:
    """The summary of ``gyro-fmu rom``: the LTI model's signals and poles and the sense figures.

    Parameters
    ----------
    design : Design or ModalModel
        The device.
    rates : sequence of 3 floats
        Constant die rate of the LTI model [rad/s] (affects the poles only: the scale factor,
        mode split and bandwidth are small-signal figures at zero rate).
    drive_amplitude : float
        Drive amplitude [rad] for the scale factor.

    Returns
    -------
    RomSummary
    """
    mm = modal_model(design)
    r = rate_vector(rates)
    sys = gyro_lti(mm, r)
    poles = np.asarray(control.poles(sys)) / (2 * np.pi)
    poles = poles[np.lexsort((poles.real, poles.imag))]
    sf = mechanical_scale_factor(mm, drive_amplitude)
    return RomSummary(
        states=tuple(sys.state_labels), inputs=tuple(sys.input_labels),
        outputs=tuple(sys.output_labels), rates_rad_s=tuple(r.tolist()),
        poles_hz=tuple(complex(p) for p in poles),
        natural_frequencies_hz=tuple(mm.natural_frequencies_hz.tolist()),
        coupling=float(mm.g), coupling_rigid=float(mm.g_rigid),
        angular_gain=float(mm.angular_gain), drive_amplitude_rad=float(drive_amplitude),
        scale_factor_rad_per_rad_s=sf.amplitude, scale_factor_in_phase_rad_per_rad_s=sf.in_phase,
        mode_split_hz=mode_split_hz(mm), bandwidth_hz=sense_bandwidth_hz(mm, drive_amplitude),
        minus_3db_hz=sense_minus_3db_hz(mm, drive_amplitude))
