"""An initialised FMU instance through fmpy's ``FMU2Slave``, for the tests that step an FMU
themselves: instantiate, set up the experiment at t = 0, set start values (Real, Integer or
Boolean by the variable's type), initialise."""

from __future__ import annotations

import os

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def initialized_slave(path: str | os.PathLike, name: str = "slave", start: dict | None = None,
                      unzip_dir: str | None = None) -> tuple[FMU2Slave, dict[str, int]]:
    """``(fmu, value references by name)`` of an initialised instance of the FMU at ``path``.

    Parameters
    ----------
    path : path
        The ``.fmu`` file.
    name : str
        Instance name.
    start : dict, optional
        Start values ``{variable: value}``, set before initialisation.
    unzip_dir : str, optional
        An extraction of the FMU to use (default: a new one).
    """
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    types = {v.name: v.type for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip_dir or extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    for kind, setter, convert in (("Real", fmu.setReal, float), ("Integer", fmu.setInteger, int),
                                  ("Boolean", fmu.setBoolean, bool)):
        names = [k for k in (start or {}) if types[k] == kind]
        if names:
            setter([vr[k] for k in names], [convert(start[k]) for k in names])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, vr
