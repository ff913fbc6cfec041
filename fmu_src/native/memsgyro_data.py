"""The native MemsGyro.fmu (:data:`MEMS_GYRO`): the linear model of the Python MemsGyro slave
with its per-step code in C (``memsgyro.c``).

The build designs the device: the modal analysis of the nominal design and, with tether
deviations, the imperfect device's reduced matrices
(:func:`~reduced_order.models.reductors.device_modal_model`). What the C needs of it is baked
by :func:`memsgyro_data` as constants named ``MG_...``: the 4 x 4 mass and stiffness matrices,
the gyroscopic couplings, the critical damping constants ``omega_i M_i`` of the nominal design
(the run-time quality factors divide them, as
:func:`~reduced_order.models.reductors.modal_model_from_analysis` does), the inertial
participations, the bounce participation mass, the calculated parameters and the outputs'
bounds, all of the device at the design's reference temperature. The quality factors, the
damping axis, the drive-tilt damping couplings, the material's temperature fields, the
``temperature``, the initial conditions, the noise and ``rate_step_kick`` stay parameters of the
native FMU: the C builds the damping from them and scales the whole model by similarity to the
material at ``temperature`` (:func:`~reduced_order.models.temperature.modal_model_at_temperature`).
The geometric nonlinearity is not part of it: the native MemsGyro.fmu has no
``geometric_nonlinearity`` parameter (:data:`~fmu_src.native.spec.NOT_NATIVE`; the stretching
in the carrier-level equations needs a nonlinear stepper, which stays in the Python FMU).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from reduced_order.models.modal_model import ModalModel
from reduced_order.models.reductors import critical_damping, device_modal_model
from reduced_order.physics.design import Design
from reduced_order.physics.imperfect_tethers import deviations_from_parameters
from reduced_order.signals import INITIAL_CONDITIONS, MEMS_GYRO_OUTPUTS, TETHER_DEVIATIONS

from .spec import NOT_NATIVE, NativeSpec

__all__ = ["RUN_TIME_PARAMETERS", "MEMS_GYRO", "memsgyro_data"]

#: the Design parameters that stay parameters of the native FMU: the damping and the material
#: over temperature
RUN_TIME_PARAMETERS = frozenset({"Q_drive", "Q_tilt", "Q_bounce", "Q_tilt_2", "Q_tilt_3",
                                 "damping_axis_angle", "damping_coupling_2",
                                 "damping_coupling_3", "youngs_modulus_tc", "thermal_expansion",
                                 "q_temperature_exponent", "reference_temperature"})
_DESIGN_NAMES = tuple(p.name for p in Design.parameters())
_CONSTANTS = frozenset(n for n in _DESIGN_NAMES if n not in RUN_TIME_PARAMETERS) | frozenset(
    p.name for p in TETHER_DEVIATIONS)
#: the coordinates (drive, tilt, bounce) whose critical damping constant omega M the C divides
#: by the run-time Q
_DAMPED_COORDINATES = (0, 1, 3)


def _design(values: Mapping[str, Any]) -> Design:
    """The nominal design from the build-time parameter values (as the Python slave)."""
    return Design(**{n: float(values[n]) for n in _DESIGN_NAMES})


def _device_model(design: Design, values: Mapping[str, Any]) -> ModalModel:
    """The modal model of the (possibly imperfect) device; ValueError names a deviation
    parameter that breaks a relation to the design."""
    deviations = deviations_from_parameters(
        design, {p.name: float(values[p.name]) for p in TETHER_DEVIATIONS})
    return device_modal_model(design, deviations)


def _critical_damping(design: Design) -> list[float]:
    """``omega_i M_i`` of the nominal design's drive, tilt and bounce modes (of the rigid or
    the elastic rotor) [N m s/rad, N m s/rad, N s/m]: ``C_ii = omega_i M_i / Q_i``."""
    return [float(c) for c in critical_damping(design)[list(_DAMPED_COORDINATES)]]


def _output_bounds(frequencies_hz: np.ndarray) -> list[float]:
    """The range of each output, in the order of MEMS_GYRO_OUTPUTS, as the Python slave sets
    it: a displacement [rad, m] that of its initial condition, its rate of change [rad/s, m/s]
    that times the highest modal angular frequency."""
    displacement = {p.name.removeprefix("initial_"): p.maximum for p in INITIAL_CONDITIONS}
    omega = 2.0 * math.pi * float(np.max(frequencies_hz))
    bounds = []
    for p in MEMS_GYRO_OUTPUTS:
        bound = displacement[p.name.removesuffix("_dot")]
        bounds.append(bound * (omega if p.name.endswith("_dot") else 1.0))
    return bounds


def memsgyro_data(values: Mapping[str, Any]) -> dict[str, Any]:
    """The device's baked data at the design's reference temperature, C constants ``MG_...``
    (SI units).

    Parameters
    ----------
    values : mapping
        The build-time value of every parameter of the Python MemsGyro FMU by name.

    Returns
    -------
    dict
        ``MG_MASS``, ``MG_STIFFNESS`` (4 x 4, row-major, coordinates theta_1..3, x_1),
        ``MG_G``, ``MG_G23``, ``MG_CRITICAL`` (omega M of drive, tilt, bounce),
        ``MG_INERTIAL`` (b_D, b_T, b_T), ``MG_BOUNCE_PARTICIPATION``, the calculated
        parameters ``MG_F_DRIVE``, ``MG_F_TILT``, ``MG_F_BOUNCE``, ``MG_ANGULAR_GAIN``,
        ``MG_TILT_SPLIT`` and ``MG_OUTPUT_BOUNDS`` (8, the outputs' order).
    """
    design = _design(values)
    model = _device_model(design, values)
    f = model.coupled_frequencies_hz()
    return {
        "MG_MASS": np.asarray(model.mass_matrix, dtype=float).ravel().tolist(),
        "MG_STIFFNESS": np.asarray(model.stiffness_matrix, dtype=float).ravel().tolist(),
        "MG_G": float(model.g),
        "MG_G23": float(model.g23),
        "MG_CRITICAL": _critical_damping(design),
        "MG_INERTIAL": [float(b) for b in model.inertial_participation],
        "MG_BOUNCE_PARTICIPATION": float(model.bounce_participation),
        "MG_F_DRIVE": float(f[0]),
        "MG_F_TILT": float(f[1]),
        "MG_F_BOUNCE": float(f[3]),
        "MG_ANGULAR_GAIN": float(model.angular_gain),
        "MG_TILT_SPLIT": float(f[2] - f[1]),
        "MG_OUTPUT_BOUNDS": _output_bounds(f),
    }


MEMS_GYRO = NativeSpec(name="MemsGyro", slave="fmu_src.mems_gyro_slave:MemsGyro",
                       sources=("memsgyro.c",), constant_parameters=_CONSTANTS,
                       removed=NOT_NATIVE, data=memsgyro_data)
