"""Local Sphinx extension: pages generated from the project's own declarations.

Directives (usable from MyST Markdown as ```` ```{fmu-variables} MemsGyro ```` etc.):

``fmu-variables NAME``
    The variable table of one FMU (``MemsGyro``, ``DriveElectronics``, ``SenseElectronics``,
    ``GyroSensor``): name, causality, variability, type, unit, start, ``min``, ``max`` and
    description of every variable, in value-reference order. The rows come from the slave
    class's ``variables`` (``fmu_src.*_slave``, declared from ``reduced_order.signals`` and the
    design's fields): the FMUs are built once per Sphinx run into a temporary folder with
    ``fmu_src.build.build_all`` and each slave class's declarations are recorded as the builder
    writes its modelDescription (the slave modules import their vendored package names, so the
    builder's staging is the one place where they import).
``cli-reference``
    Every ``gyro-fmu`` command with its ``--help`` text, from
    ``system_examples.cli.build_parser()``.

``fmu_variable_rows(name)`` and ``cli_help_texts()`` return the same data as plain Python
objects (the tests compare the tables with the built FMUs' modelDescription).
"""

from __future__ import annotations

import argparse
import functools
import os
import tempfile
from typing import Any

from docutils import nodes
from docutils.parsers.rst import Directive

from fmu_src.build import FMU_NAMES

COLUMNS = ("name", "causality", "variability", "type", "unit", "start", "min", "max",
           "description")
#: terminal width of the generated --help texts (argparse reads COLUMNS)
HELP_WIDTH = 100


def _number(value: Any, kind: str) -> str:
    if value is None:
        return ""
    if kind == "Boolean":
        return "true" if value else "false"
    if kind == "Integer":
        return str(int(value))
    return f"{float(value):.10g}"


def _row(var: Any) -> dict[str, str]:
    return {"name": var.name, "causality": var.causality, "variability": var.fmi_variability,
            "type": var.type, "unit": var.unit if var.type == "Real" else "",
            "start": _number(var.start, var.type), "min": _number(var.minimum, var.type),
            "max": _number(var.maximum, var.type), "description": var.description}


@functools.lru_cache(maxsize=1)
def _declarations() -> dict[str, tuple[dict[str, str], ...]]:
    """``{FMU name: rows}``: every slave class's variables, recorded during one build."""
    from fmu_src import fmu_builder
    from fmu_src.build import build_all

    recorded: dict[str, tuple[dict[str, str], ...]] = {}
    original = fmu_builder.model_description

    def recording(slave_class: Any, model_identifier: str, guid: str) -> bytes:
        recorded[slave_class.__name__] = tuple(_row(v) for v in slave_class.variables)
        return original(slave_class, model_identifier, guid)

    fmu_builder.model_description = recording
    try:
        with tempfile.TemporaryDirectory(prefix="gyro_docs_fmus_") as tmp:
            build_all(tmp)
    finally:
        fmu_builder.model_description = original
    missing = set(FMU_NAMES) - set(recorded)
    if missing:
        raise RuntimeError(f"the build declared no variables for {sorted(missing)}")
    return recorded


def fmu_variable_rows(name: str) -> tuple[dict[str, str], ...]:
    """The variable table of the FMU ``name``: one dict per variable, keys ``COLUMNS``."""
    if name not in FMU_NAMES:
        raise ValueError(f"unknown FMU {name!r}; expected one of {FMU_NAMES}")
    return _declarations()[name]


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:  # argparse keeps its sub-parsers only here
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def cli_help_texts() -> dict[str, str]:
    """``{"gyro-fmu": top-level help, "gyro-fmu <command>": its --help, ...}``."""
    from system_examples.cli import build_parser

    saved = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = str(HELP_WIDTH)
    try:
        parser = build_parser()
        texts = {parser.prog: parser.format_help()}
        for name, sub in _subcommands(parser).items():
            texts[f"{parser.prog} {name}"] = sub.format_help()
    finally:
        if saved is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = saved
    return texts


def _table(rows: tuple[dict[str, str], ...]) -> nodes.table:
    table = nodes.table(classes=["fmu-variables"])
    group = nodes.tgroup(cols=len(COLUMNS))
    table += group
    for _ in COLUMNS:
        group += nodes.colspec(colwidth=1)
    head = nodes.thead()
    group += head
    header = nodes.row()
    for column in COLUMNS:
        header += nodes.entry("", nodes.paragraph(text=column))
    head += header
    body = nodes.tbody()
    group += body
    for r in rows:
        row = nodes.row()
        for column in COLUMNS:
            text = r[column]
            content = nodes.literal(text=text) if column == "name" and text else nodes.Text(text)
            row += nodes.entry("", nodes.paragraph("", "", content))
        body += row
    return table


class FmuVariables(Directive):
    """``fmu-variables NAME``: the generated variable table of one FMU."""

    required_arguments = 1
    has_content = False

    def run(self) -> list[nodes.Node]:
        try:
            rows = fmu_variable_rows(self.arguments[0])
        except ValueError as exc:
            raise self.error(str(exc)) from exc
        return [_table(rows)]


class CliReference(Directive):
    """``cli-reference``: one section per ``gyro-fmu`` command with its ``--help`` text."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        out: list[nodes.Node] = []
        for title, text in cli_help_texts().items():
            section = nodes.section(ids=[nodes.make_id(f"cli {title}")], names=[title])
            section += nodes.title(text=title)
            section += nodes.literal_block(text, text, language="text")
            out.append(section)
        return out


def setup(app: Any) -> dict[str, Any]:
    app.add_directive("fmu-variables", FmuVariables)
    app.add_directive("cli-reference", CliReference)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
