"""Post-processing of the modelDescription.xml written by pythonfmu 0.7.0.

pythonfmu writes no units, no ``<UnitDefinitions>`` and no ``<InitialUnknowns>``.
:func:`patch_model_description` adds them from the slave class metadata
(:meth:`fmu_src.slave_base.GyroSlaveBase.fmu_metadata`), rebuilds ``<ModelStructure>`` and puts
the elements in the order of the FMI 2.0 schema.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping
from typing import Any

from .units import base_exponents

__all__ = ["patch_model_description"]

# FMI 2.0 fmiModelDescription children, in schema order
_ROOT_ORDER = ("ModelExchange", "CoSimulation", "UnitDefinitions", "TypeDefinitions",
               "LogCategories", "DefaultExperiment", "VendorAnnotations", "ModelVariables",
               "ModelStructure")
_SV_ATTR_ORDER = ("name", "valueReference", "description", "causality", "variability", "initial",
                  "canHandleMultipleSetPerTimeInstant")
_REAL_ATTR_ORDER = ("declaredType", "quantity", "unit", "displayUnit", "relativeQuantity", "min",
                    "max", "nominal", "unbounded", "start", "derivative", "reinit")
_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")


def _reorder(attrib: Mapping[str, str], order: tuple[str, ...]) -> dict[str, str]:
    known = {k: attrib[k] for k in order if k in attrib}
    known.update({k: v for k, v in attrib.items() if k not in known})
    return known


def _set_attrib(elem: ET.Element, attrib: dict[str, str]) -> None:
    elem.attrib.clear()
    elem.attrib.update(attrib)


def _unit_definitions(units: set[str]) -> ET.Element:
    defs = ET.Element("UnitDefinitions")
    for name in sorted(units):
        unit = ET.SubElement(defs, "Unit", {"name": name})
        ET.SubElement(unit, "BaseUnit", {k: str(v) for k, v in base_exponents(name).items()})
    return defs


def _default_experiment(experiment: Any) -> ET.Element:
    attrib = {}
    for attr, key in (("start_time", "startTime"), ("stop_time", "stopTime"),
                      ("tolerance", "tolerance"), ("step_size", "stepSize")):
        value = getattr(experiment, attr, None)
        if value is not None:
            attrib[key] = repr(float(value))
    return ET.Element("DefaultExperiment", attrib)


def patch_model_description(
    xml: bytes,
    metadata: Mapping[str, Mapping[str, Any]] | None = None,
    default_experiment: Any = None,
) -> bytes:
    """Add units, descriptions, UnitDefinitions and a complete ModelStructure.

    Parameters
    ----------
    xml : bytes
        modelDescription.xml as written by pythonfmu.
    metadata : mapping, optional
        ``{variable name: {"unit", "description", "causality", "depends_on", "start"}}``
        (:meth:`~fmu_src.slave_base.GyroSlaveBase.fmu_metadata`). Without it only the
        ModelStructure is completed.
    default_experiment : pythonfmu.DefaultExperiment, optional
        Written when the XML has no ``<DefaultExperiment>`` yet.

    Returns
    -------
    bytes
        The patched modelDescription.xml (UTF-8, with XML declaration).

    Raises
    ------
    ValueError
        If the metadata and the XML disagree (unknown or missing variable, causality mismatch)
        or a unit string cannot be parsed.
    """
    root = ET.fromstring(xml)
    model_vars = root.find("ModelVariables")
    if model_vars is None:
        raise ValueError("modelDescription.xml has no <ModelVariables>")
    svs = list(model_vars.findall("ScalarVariable"))
    index_of = {sv.get("name"): i + 1 for i, sv in enumerate(svs)}

    if metadata is not None:
        missing = set(metadata) - set(index_of)
        extra = set(index_of) - set(metadata)
        if missing or extra:
            raise ValueError(f"metadata/XML mismatch: missing in XML {sorted(missing)}, "
                             f"without metadata {sorted(extra)}")
    units: set[str] = set()
    for sv in svs:
        meta = metadata.get(sv.get("name")) if metadata is not None else None
        type_elem = next((c for c in sv if c.tag in _TYPES), None)
        if meta is not None:
            if sv.get("causality", "local") != meta["causality"]:
                raise ValueError(f"variable {sv.get('name')!r}: causality {sv.get('causality')!r} "
                                 f"in XML, {meta['causality']!r} in metadata")
            attrib = dict(sv.attrib)
            attrib["description"] = meta["description"]
            _set_attrib(sv, _reorder(attrib, _SV_ATTR_ORDER))
            if type_elem is not None and type_elem.tag == "Real":
                real = dict(type_elem.attrib)
                base_exponents(meta["unit"])  # raises on a bad unit string
                real["unit"] = meta["unit"]
                if meta.get("start") is not None:
                    real["start"] = repr(float(meta["start"]))  # shortest exact round trip
                _set_attrib(type_elem, _reorder(real, _REAL_ATTR_ORDER))
        if type_elem is not None and type_elem.get("unit"):
            units.add(type_elem.get("unit"))

    for old in root.findall("UnitDefinitions"):
        root.remove(old)
    if units:
        root.append(_unit_definitions(units))
    if root.find("DefaultExperiment") is None and default_experiment is not None:
        root.append(_default_experiment(default_experiment))

    # ModelStructure: Outputs and InitialUnknowns, in ascending variable index
    for old in root.findall("ModelStructure"):
        root.remove(old)
    structure = ET.SubElement(root, "ModelStructure")
    outputs = [sv for sv in svs if sv.get("causality") == "output"]
    if outputs:
        node = ET.SubElement(structure, "Outputs")
        for sv in outputs:
            attrib = {"index": str(index_of[sv.get("name")])}
            meta = metadata.get(sv.get("name")) if metadata is not None else None
            if meta is not None and meta.get("depends_on") is not None:
                attrib["dependencies"] = " ".join(str(index_of[d]) for d in sorted(
                    meta["depends_on"], key=index_of.__getitem__))
            ET.SubElement(node, "Unknown", attrib)
    initial_unknowns = [
        sv for sv in svs
        if (sv.get("causality") == "output"
            and sv.get("initial", "calculated") in ("approx", "calculated"))
        or sv.get("causality") == "calculatedParameter"
    ]
    if initial_unknowns:
        node = ET.SubElement(structure, "InitialUnknowns")
        for sv in initial_unknowns:
            ET.SubElement(node, "Unknown", {"index": str(index_of[sv.get("name")])})

    children = sorted(root, key=lambda c: _ROOT_ORDER.index(c.tag) if c.tag in _ROOT_ORDER else 99)
    for child in list(root):
        root.remove(child)
    root.extend(children)
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8",
                                                                     xml_declaration=False) + b"\n"
