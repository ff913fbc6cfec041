"""The units of the co-simulation: what the master steps.

* :class:`Unit` -- the protocol: named inputs and outputs, ``set_inputs``, ``do_step``,
  ``get_outputs``, ``close``;
* :class:`FmuUnit` -- an FMI 2.0 co-simulation FMU through fmpy's :class:`fmpy.fmi2.FMU2Slave`
  with preallocated ctypes buffers;
* :class:`PythonPlant`, :class:`PythonElectronics` -- the same plant step and readout in-process
  (the FMUs carry copies of that code).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

from reduced_order.constants import PICKOFF_NOISE, ROOM_TEMPERATURE
from reduced_order.models.electronics import (
    DRIVE_OUTPUTS,
    SENSE_OUTPUTS,
    DriveElectronics,
    SenseElectronics,
)
from reduced_order.models.plant import BUFFER_INDEX, Plant
from reduced_order.models.readout import Readout
from reduced_order.signals import (
    DRIVE_ELECTRONICS_INPUTS,
    MECHANICAL_INPUTS,
    MEMS_GYRO_OUTPUTS,
    RATES,
    SENSE_ELECTRONICS_INPUTS,
    names,
)

__all__ = ["PLANT_INPUTS", "PLANT_OUTPUTS", "DRIVE_INPUTS", "SENSE_INPUTS", "Unit", "PythonPlant",
           "PythonElectronics", "FmuUnit"]

#: the MemsGyro inputs and outputs the loop uses (rates, drive and rebalance torques; pickoffs)
PLANT_INPUTS = names(RATES + MECHANICAL_INPUTS[:3])
PLANT_OUTPUTS = names(MEMS_GYRO_OUTPUTS[:6])
DRIVE_INPUTS = names(DRIVE_ELECTRONICS_INPUTS)
SENSE_INPUTS = names(SENSE_ELECTRONICS_INPUTS)


class Unit:
    """What the master steps: named inputs and outputs, set, step, get, close.

    Attributes
    ----------
    inputs, outputs : tuple of str
        Signal names, in the order of :meth:`set_inputs` and :meth:`get_outputs`.
    """

    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()

    def set_inputs(self, values: Sequence[float]) -> None:
        """Hold ``values`` (ordered as :attr:`inputs`, SI units) over the next step.

        Parameters
        ----------
        values : sequence of float
            One value per input.
        """
        raise NotImplementedError

    def do_step(self, t: float, h: float) -> None:
        """Advance from ``t`` to ``t + h``.

        Parameters
        ----------
        t : float
            Current communication point [s].
        h : float
            Communication step [s].
        """
        raise NotImplementedError

    def get_outputs(self) -> list[float]:
        """The outputs at the current communication point, ordered as :attr:`outputs`."""
        raise NotImplementedError

    def close(self) -> None:
        """Release the unit (an FMU instance is terminated and freed); idempotent."""


class PythonPlant(Unit):
    """The plant in-process: MemsGyro.fmu's communication step
    (:class:`reduced_order.models.plant.Plant`) without the FMU around it.

    As MemsGyro.fmu, the rate inputs are samples of a smooth motion by default, and with
    ``rate_step_kick`` a change is a true rate step; with ``nonlinearity`` (MemsGyro's
    ``geometric_nonlinearity``) the tethers' stretching terms act; with ``noise_seed`` (its
    ``noise_enabled`` and ``noise_seed``) the Brownian forces of the damping at ``temperature``.
    Equal parameters and seeds give MemsGyro.fmu's record.

    Parameters
    ----------
    model : reduced_order.ModalModel
        The reduced model (symmetric or imperfect device).
    nonlinearity : reduced_order.models.geometric_nonlinearity.GeometricNonlinearity, optional
        The device's geometric-nonlinearity terms (default: the linear model).
    rate_step_kick : bool
        A change of the rate inputs is a true rate step (default false: a smooth motion).
    noise_seed : int, optional
        Seed of the Brownian forces (default: no noise).
    temperature : float
        Temperature of the Brownian forces [K].
    """

    inputs = PLANT_INPUTS
    outputs = PLANT_OUTPUTS
    _INPUT_SLOTS = [BUFFER_INDEX[n] for n in PLANT_INPUTS]
    _OUTPUT_SLOTS = [BUFFER_INDEX[n] for n in PLANT_OUTPUTS]

    def __init__(self, model, nonlinearity=None, rate_step_kick: bool = False,
                 noise_seed: int | None = None, temperature: float = ROOM_TEMPERATURE) -> None:
        self.model = model
        self.f_drive = model.drive_frequency_hz  # the MemsGyro FMU's f_drive
        self._plant = Plant(model, nonlinearity, rate_step_kick=rate_step_kick,
                            noise_seed=noise_seed, temperature=temperature)
        self._buf = self._plant.buffer

    def set_inputs(self, values: Sequence[float]) -> None:
        self._buf[self._INPUT_SLOTS] = values

    def do_step(self, t: float, h: float) -> None:
        self._plant.advance(h)

    def get_outputs(self) -> list[float]:
        return self._buf[self._OUTPUT_SLOTS].tolist()


class PythonElectronics(Unit):
    """The discrete-time drive or sense electronics run in-process as a unit, behind the
    readout of the electronics FMUs (:class:`reduced_order.models.readout.Readout`).

    Parameters
    ----------
    electronics : DriveElectronics or SenseElectronics
        The algorithm (:mod:`reduced_order.models.electronics`).
    noise_seed : int, optional
        Seed of the readout noise (the FMU's ``noise_enabled`` and ``noise_seed``; default: no
        noise).
    pickoff_noise : float
        Pickoff noise density [rad/sqrt(Hz)].
    flicker_corner : float
        1/f corner of the demodulated channels [Hz] (sense electronics; 0: none).
    adc_lsb : float
        Quantisation step of the angle inputs [rad] (0: none).
    """

    def __init__(self, electronics: DriveElectronics | SenseElectronics, *,
                 noise_seed: int | None = None, pickoff_noise: float = PICKOFF_NOISE,
                 flicker_corner: float = 0.0, adc_lsb: float = 0.0) -> None:
        self.electronics = electronics
        if isinstance(electronics, DriveElectronics):
            self.inputs, self.outputs = DRIVE_INPUTS, DRIVE_OUTPUTS
        else:
            self.inputs, self.outputs = SENSE_INPUTS, SENSE_OUTPUTS
        self._u: Sequence[float] = (0.0,) * len(self.inputs)
        self._readout = Readout(electronics, noise_seed=noise_seed, pickoff_noise=pickoff_noise,
                                flicker_corner=flicker_corner, adc_lsb=adc_lsb)

    def set_inputs(self, values: Sequence[float]) -> None:
        self._u = values

    def do_step(self, t: float, h: float) -> None:
        self._readout.step(h, self._u)

    def get_outputs(self) -> list[float]:
        return self.electronics.outputs.tolist()


_EXTRACTED: dict[tuple[str, int, int], str] = {}


def _extracted(path: Path) -> str:
    """Extract an FMU once per process and reuse the folder (removed at exit).

    Extracting costs a few milliseconds per unit, and an experiment makes three units per run:
    one folder per FMU file (keyed by path, modification time and size) serves them all.
    """
    import atexit
    import shutil

    from fmpy import extract

    st = path.stat()
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    d = _EXTRACTED.get(key)
    if d is None or not Path(d).is_dir():
        d = _EXTRACTED[key] = extract(str(path))
        atexit.register(shutil.rmtree, d, True)
    return d


def _settable(md, parameters: Mapping[str, float], fmu_name: str) -> dict[str, float]:
    """``parameters`` without the FMU's constants, each of which must have the value given."""
    constants = {v.name: v for v in md.modelVariables if v.variability == "constant"}
    for name in parameters.keys() & constants.keys():
        start = str(constants[name].start)
        built = float({"true": 1.0, "false": 0.0}.get(start, start))
        if not math.isclose(float(parameters[name]), built, rel_tol=1e-12, abs_tol=1e-300):
            raise ValueError(f"{fmu_name} was built with {name} = {built:g}, the run needs "
                             f"{float(parameters[name]):g}: build it for this device")
    return {k: v for k, v in parameters.items() if k not in constants}


class FmuUnit(Unit):
    """An FMI 2.0 co-simulation FMU driven through fmpy's ``FMU2Slave``.

    Parameters
    ----------
    path : path
        The ``.fmu`` file.
    inputs, outputs : sequence of str
        The variables the master sets / reads each step, in that order.
    parameters : mapping, optional
        Start values to set before initialisation ``{name: value}`` (Real, Integer or
        Boolean variables). A parameter that the FMU has as a constant (a native FMU's design,
        fixed when it was built) is not set but must have that value (``ValueError``).
    instance_name : str, optional
    unzip_dir : path, optional
        An extracted copy of the FMU to use (default: extracted once per process into a
        temporary folder that is removed at exit, see :func:`_extracted`).
    """

    def __init__(self, path: str | os.PathLike, inputs: Sequence[str], outputs: Sequence[str],
                 parameters: Mapping[str, float] | None = None, instance_name: str | None = None,
                 unzip_dir: str | os.PathLike | None = None) -> None:
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave, fmi2Real, fmi2ValueReference

        self.path = Path(path)
        self.md = read_model_description(str(self.path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        missing = [n for n in (*inputs, *outputs, *(parameters or {})) if n not in self.vr]
        if missing:
            raise ValueError(f"{self.path.name} has no variable(s) {missing}")
        parameters = _settable(self.md, parameters or {}, self.path.name)
        self.unzip_dir = str(unzip_dir) if unzip_dir is not None else _extracted(self.path)
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip_dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=instance_name or self.path.stem)
        self.inputs = tuple(inputs)
        self.outputs = tuple(outputs)
        self._in_vr = (fmi2ValueReference * len(inputs))(*(self.vr[n] for n in inputs))
        self._in_val = (fmi2Real * len(inputs))()
        self._out_vr = (fmi2ValueReference * len(outputs))(*(self.vr[n] for n in outputs))
        self._out_val = (fmi2Real * len(outputs))()
        self._n_in, self._n_out = len(inputs), len(outputs)
        fmu = self.fmu
        fmu.instantiate(loggingOn=False)
        self._alive = True
        try:
            fmu.setupExperiment(startTime=0.0)
            for kind, setter, convert in (("Real", fmu.setReal, float),
                                          ("Integer", fmu.setInteger, int),
                                          ("Boolean", fmu.setBoolean, bool)):
                names = [n for n in parameters or {} if self.types[n] == kind]
                if names:
                    setter([self.vr[n] for n in names], [convert(parameters[n]) for n in names])
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
        except Exception as exc:
            self._alive = False
            try:
                fmu.freeInstance()
            except Exception:  # pragma: no cover - best effort
                pass
            raise RuntimeError(f"{self.path.name}: initialisation failed ({exc})") from exc
        self._comp = fmu.component
        self._set = fmu.fmi2SetReal
        self._get = fmu.fmi2GetReal
        self._do = fmu.fmi2DoStep

    def get(self, names: Sequence[str]) -> list[float]:
        """Current values of any variables (parameters, calculated parameters, outputs); an
        Integer or Boolean variable as a float.

        Parameters
        ----------
        names : sequence of str
            FMU variable names.
        """
        getters = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger,
                   "Boolean": self.fmu.getBoolean}
        return [float(getters[self.types[n]]([self.vr[n]])[0]) for n in names]

    def set_inputs(self, values: Sequence[float]) -> None:
        self._in_val[:] = values
        self._set(self._comp, self._in_vr, self._n_in, self._in_val)

    def do_step(self, t: float, h: float) -> None:
        self._do(self._comp, t, h, 1)

    def get_outputs(self) -> list[float]:
        self._get(self._comp, self._out_vr, self._n_out, self._out_val)
        return self._out_val[:]

    def close(self) -> None:
        """Terminate and free the instance (the extracted folder stays, see :func:`_extracted`)."""
        if self._alive:
            self._alive = False
            try:
                self.fmu.terminate()
            finally:
                self.fmu.freeInstance()
