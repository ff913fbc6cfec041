"""FMU instances through fmpy's ``FMU2Slave``, for the tests that step an FMU themselves: an
initialised one (instantiate, set up the experiment at t = 0, set start values (Real, Integer or
Boolean by the variable's type), initialise), an instantiated one whose log messages are
collected per instance, and the log of an initialisation that must fail."""

from __future__ import annotations

import itertools
import os
from ctypes import byref

import fmpy
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.logging import addLoggerProxy

# fmpy's logger proxy (which formats the variadic message) keeps ONE Python logger for the
# process, so every instance's messages reach _route; each instance's callbacks carry their own
# componentEnvironment, which the FMU passes back: _route files the message under it.
_ROUTES: dict[int, list[tuple[str, int, str]]] = {}
#: the messages that came with no instance's componentEnvironment:
#: ``(environment, instance, status, message)``
STRAY: list[tuple[int, str, int, str]] = []
_ENVIRONMENTS = itertools.count(0x1000)


def _route(env, instance, status, category, message) -> None:
    entry = (instance.decode(), status, message.decode())
    if env in _ROUTES:
        _ROUTES[env].append(entry)
    else:
        STRAY.append((env, *entry))


_ROUTE_LOGGER = fmi2CallbackLoggerTYPE(_route)


def logged_slave(unzip_dir: str | os.PathLike, guid: str, model_identifier: str, name: str,
                 logging_on: bool = False) -> tuple[FMU2Slave, list[tuple[str, int, str]]]:
    """``(fmu, messages)``: an instantiated FMU and the list its log messages
    ``(instance name, status, message)`` are appended to, through its own callbacks.

    Parameters
    ----------
    unzip_dir : path
        The extracted FMU.
    guid, model_identifier : str
        From its modelDescription.
    name : str
        Instance name.
    logging_on : bool
        fmi2Instantiate's ``loggingOn``.
    """
    env = next(_ENVIRONMENTS)
    messages = _ROUTES.setdefault(env, [])
    cb = fmi2CallbackFunctions()
    cb.logger = _ROUTE_LOGGER
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
    cb.componentEnvironment = env
    addLoggerProxy(byref(cb))
    fmu = FMU2Slave(guid=guid, unzipDirectory=str(unzip_dir), modelIdentifier=model_identifier,
                    instanceName=name)
    fmu.instantiate(callbacks=cb, loggingOn=logging_on)
    fmu.logged_slave_callbacks = cb  # kept as long as the instance
    return fmu, messages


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
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip_dir or extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    vr = _set_start(fmu, md, start or {})
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, vr


def _set_start(fmu: FMU2Slave, md, start: dict) -> dict[str, int]:
    """Set the start values ``{variable: value}`` by each variable's type; the value references
    by name."""
    vr = {v.name: v.valueReference for v in md.modelVariables}
    types = {v.name: v.type for v in md.modelVariables}
    for kind, setter, convert in (("Real", fmu.setReal, float), ("Integer", fmu.setInteger, int),
                                  ("Boolean", fmu.setBoolean, bool)):
        names = [k for k in start if types[k] == kind]
        if names:
            setter([vr[k] for k in names], [convert(start[k]) for k in names])
    return vr


def refused_initialisation_log(path: str | os.PathLike, start: dict,
                               unzip_dir: str | None = None, name: str = "refused") -> str:
    """The log of an initialisation that must fail: the start values set (by type), and
    ``fmi2ExitInitializationMode`` raising; the instance's messages joined by spaces.

    Parameters
    ----------
    path : path
        The ``.fmu`` file.
    start : dict
        Start values ``{variable: value}``.
    unzip_dir : str, optional
        An extraction of the FMU to use (default: a new one).
    name : str
        Instance name.
    """
    md = read_model_description(str(path))
    fmu, messages = logged_slave(unzip_dir or extract(str(path)), md.guid,
                                 md.coSimulation.modelIdentifier, name)
    try:
        fmu.setupExperiment(startTime=0.0)
        _set_start(fmu, md, start)
        fmu.enterInitializationMode()
        with pytest.raises(FMICallException):
            fmu.exitInitializationMode()
    finally:
        fmu.freeInstance()
    return " ".join(m for _, _, m in messages)
