"""modelDescription.xml of an FMU, written from the slave class's declarations.

Every variable comes from :attr:`fmu_src.slave_base.GyroSlaveBase.variables` (name, value
reference, type, causality, variability, unit, description, range as ``min`` and ``max``,
start), with ``<UnitDefinitions>`` (:mod:`fmu_src.units`), the DefaultExperiment, the log
categories of the runtime and a complete ``<ModelStructure>`` (Outputs with their dependencies,
InitialUnknowns); the elements follow the order of the FMI 2.0 schema.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from typing import Any

from reduced_order.version import __version__

from .units import ROOT_UNITS, base_exponents

__all__ = ["LOG_CATEGORIES", "model_description"]

#: the categories the runtime logs under (fmu_src/runtime/fmi2_bridge.c)
LOG_CATEGORIES = {
    "logStatusError": "errors: a call returned fmi2Error",
    "logStatusWarning": "warnings: e.g. a rejected step (fmi2Discard)",
    "logAll": "informative messages (with debug logging on)",
}
_CO_SIMULATION = {
    "needsExecutionTool": "false",
    "canHandleVariableCommunicationStepSize": "true",
    "maxOutputDerivativeOrder": "0",
    "canRunAsynchronuously": "false",
    "canBeInstantiatedOnlyOncePerProcess": "false",
    "canNotUseMemoryManagementFunctions": "false",
    "canGetAndSetFMUstate": "true",
    "canSerializeFMUstate": "true",
    "providesDirectionalDerivative": "false",
}


def _number(value: float, kind: str) -> str:
    if kind == "Integer":
        return str(int(value))
    if kind == "Boolean":
        return "true" if value else "false"
    return repr(float(value))  # shortest exact round trip


def model_description(slave_class: Any, model_identifier: str, guid: str,
                      source_files: Sequence[str] = ()) -> bytes:
    """modelDescription.xml for a :class:`~fmu_src.slave_base.GyroSlaveBase` subclass.

    Parameters
    ----------
    slave_class : type
        The slave class (its ``variables``, ``description``, ``author``, ``version``,
        ``default_experiment`` and value references).
    model_identifier : str
        The CoSimulation modelIdentifier (the binary's name).
    guid : str
        The FMU's GUID.
    source_files : sequence of str
        The C files in ``sources/`` an importer compiles the binary from (``<SourceFiles>``;
        none for an FMU whose binary runs Python).

    Returns
    -------
    bytes
        The XML document (UTF-8, with declaration).

    Raises
    ------
    ValueError
        If a unit string cannot be parsed or there is no default experiment.
    """
    experiment = slave_class.default_experiment
    if experiment is None:
        raise ValueError(f"{slave_class.__name__} must define default_experiment")
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": slave_class.__name__, "guid": guid,
        "description": slave_class.description, "author": slave_class.author,
        "version": slave_class.version, "generationTool": f"mems-gyro-fmu {__version__}",
        "variableNamingConvention": "flat", "numberOfEventIndicators": "0"})
    co_simulation = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": model_identifier, **_CO_SIMULATION,
        "canInterpolateInputs": "true" if slave_class.input_derivatives else "false"})
    if source_files:
        files = ET.SubElement(co_simulation, "SourceFiles")
        for name in source_files:
            ET.SubElement(files, "File", {"name": name})
    units = sorted({v.unit for v in slave_class.variables if v.type == "Real"})
    defs = ET.SubElement(root, "UnitDefinitions")
    for name in units:
        unit = ET.SubElement(defs, "Unit", {"name": name})
        if name not in ROOT_UNITS:  # those have no integer BaseUnit form: the name only
            ET.SubElement(unit, "BaseUnit", {k: str(e) for k, e in base_exponents(name).items()})
    categories = ET.SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES.items():
        ET.SubElement(categories, "Category", {"name": name, "description": text})
    ET.SubElement(root, "DefaultExperiment", {
        "startTime": repr(float(experiment.start_time)),
        "stopTime": repr(float(experiment.stop_time)),
        "tolerance": repr(float(experiment.tolerance)),
        "stepSize": repr(float(experiment.step_size))})
    model_vars = ET.SubElement(root, "ModelVariables")
    index = {}
    for i, var in enumerate(slave_class.variables, start=1):
        index[var.name] = i
        attrib = {"name": var.name, "valueReference": str(slave_class.value_reference(var.name)),
                  "description": var.description, "causality": var.causality,
                  "variability": var.fmi_variability}
        if var.initial is not None:
            attrib["initial"] = var.initial
        sv = ET.SubElement(model_vars, "ScalarVariable", attrib)
        typed: dict[str, str] = {}
        if var.type == "Real":
            typed["unit"] = var.unit
        for key, bound in (("min", var.minimum), ("max", var.maximum)):
            if bound is not None:
                typed[key] = _number(bound, var.type)
        if var.start is not None:
            typed["start"] = _number(var.start, var.type)
        ET.SubElement(sv, var.type, typed)
    structure = ET.SubElement(root, "ModelStructure")
    outputs = [v for v in slave_class.variables if v.causality == "output"]
    if outputs:
        node = ET.SubElement(structure, "Outputs")
        for var in outputs:
            attrib = {"index": str(index[var.name])}
            if var.depends_on is not None:
                attrib["dependencies"] = " ".join(
                    str(index[d]) for d in sorted(var.depends_on, key=index.__getitem__))
            ET.SubElement(node, "Unknown", attrib)
    unknowns = [v for v in slave_class.variables
                if (v.causality == "output" and v.initial in (None, "approx", "calculated"))
                or v.causality == "calculatedParameter"]
    if unknowns:
        node = ET.SubElement(structure, "InitialUnknowns")
        for var in unknowns:
            ET.SubElement(node, "Unknown", {"index": str(index[var.name])})
    ET.indent(root, space="  ")
    return (b'<?xml version="1.0" encoding="UTF-8"?>\n'
            + ET.tostring(root, encoding="utf-8", xml_declaration=False) + b"\n")
