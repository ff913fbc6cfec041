"""The layers import only downward, and no module imports itself back through others.

Every ``import`` and ``from ... import`` of the project's own modules is read with :mod:`ast`,
those inside functions included, and resolved to the module it names. The layers, lowest first
(``docs/architecture.md``):

0. ``reduced_order.version``, ``.constants``, ``.signals`` — declarations; ``.results`` — the
   ``to_dict()`` of the result dataclasses
1. ``reduced_order.physics`` — the full-order device
2. ``reduced_order.models`` and the package ``reduced_order`` itself (which re-exports the core)
3. ``reduced_order.analysis`` — python-control analysis and loop design
4. ``reduced_order.studies`` — calibration, Monte Carlo
5. ``fmu_src`` — FMU slaves and their builder
6. ``system_examples`` — the co-simulation master and the demo
7. ``system_examples.cli`` — the command line, on top of everything

A module may import from its own layer and below; the import graph has no cycle; the modules
vendored into the FMUs import nothing but the standard library, numpy and scipy (and each other).
A derived value has one home (the Coriolis gain, the communication step, GyroSensor's electronics
parameters, the wiring of the three-unit loop): a pattern of the forms it has been written in
finds a second computation of it in any other module.
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("reduced_order", "fmu_src", "system_examples")
LAYERS = (  # (module prefix, layer); the longest matching prefix wins
    ("reduced_order.version", 0), ("reduced_order.constants", 0), ("reduced_order.signals", 0),
    ("reduced_order.results", 0), ("reduced_order.files", 0), ("reduced_order.progress", 0),
    ("reduced_order.physics", 1), ("reduced_order.models", 2), ("reduced_order", 2),
    ("reduced_order.analysis", 3), ("reduced_order.studies", 4), ("fmu_src", 5),
    ("system_examples", 6), ("system_examples.cli", 7),
)


def module_files() -> dict[str, Path]:
    """Dotted name -> file of every module of the three packages."""
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


MODULES = module_files()


def layer(module: str) -> int:
    """Layer of a project module (longest matching prefix of :data:`LAYERS`)."""
    best = max((p for p, _ in LAYERS if module == p or module.startswith(p + ".")), key=len)
    return dict(LAYERS)[best]


def imports(module: str) -> list[tuple[int, str]]:
    """``(line, imported project module)`` for every import in ``module``, nested ones included."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            # "from pkg import submodule" imports the submodule
            targets = [f"{target}.{a.name}" if f"{target}.{a.name}" in MODULES else target
                       for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in MODULES and "." in t:  # "pkg.mod.attr" -> "pkg.mod"
                t = t.rpartition(".")[0]
            if t in MODULES:
                found.append((node.lineno, t))
    return found


GRAPH = {m: sorted({t for _, t in imports(m)} - {m}) for m in MODULES}


def test_the_walk_sees_every_package_and_nested_imports():
    """The checker itself: it finds modules of every layer and function-level imports."""
    assert {layer(m) for m in MODULES} == set(range(8))
    nested = [(m, t) for m in MODULES for line, t in imports(m)
              if any(isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and
                     n.lineno < line <= n.end_lineno
                     for n in ast.walk(ast.parse(MODULES[m].read_text())))]
    assert nested, "no function-level import found: the walk would miss them"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_only_downward(module):
    upward = [f"{MODULES[module].relative_to(ROOT)}:{line} imports {t} (layer {layer(t)} above "
              f"{layer(module)})" for line, t in imports(module) if layer(t) > layer(module)]
    assert not upward, "\n".join(upward)


def test_no_import_cycles():
    """Depth-first search for a back edge in the module import graph."""
    state: dict[str, int] = {}  # 1: on the stack, 2: done
    stack: list[str] = []
    cycles = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for t in GRAPH[m]:
            if state.get(t) == 1:
                cycles.append(" -> ".join(stack[stack.index(t):] + [t]))
            elif t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m)
    assert not cycles, "\n".join(cycles)


#: the FMU slave modules (``fmu_src/*_slave.py``)
SLAVES = tuple(sorted(p.stem for p in (ROOT / "fmu_src").glob("*_slave.py")))


def test_the_walk_reads_the_fmu_slaves():
    """The slaves import the project by its canonical names, so the layer checks above see
    them."""
    assert len(SLAVES) == 5, SLAVES  # MemsGyro, the two electronics, GyroSensor, NullGyro
    for slave in SLAVES:
        found = {m.split(".")[0] for _, m in imports(f"fmu_src.{slave}")}
        assert {"reduced_order", "fmu_src"} <= found, slave


@pytest.mark.parametrize("slave", SLAVES)
def test_fmu_vendored_modules_need_only_numpy_and_scipy(slave):
    """What goes into an FMU (the modules its slave imports, and theirs) runs where only numpy
    and scipy are installed."""
    from fmu_src.fmu_builder import VENDORED_PACKAGES, vendored_modules

    allowed = {"numpy", "scipy"} | set(sys.stdlib_module_names) | set(VENDORED_PACKAGES)
    vendored = vendored_modules(ROOT / "fmu_src" / f"{slave}.py")
    assert "models.modal_model" in vendored["reduced_order"] or slave != "mems_gyro_slave"
    for root, modules in vendored.items():
        folder = VENDORED_PACKAGES[root][1]
        for mod in modules:
            path = folder.joinpath(*mod.split(".")).with_suffix(".py")
            for node in ast.walk(ast.parse(path.read_text())):
                names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                         [node.module] if isinstance(node, ast.ImportFrom) and not node.level
                         else [])
                for name in names:
                    assert name.split(".")[0] in allowed, f"{root}.{mod}: import {name}"


def second_computations(pattern: str, home: str) -> list[str]:
    """``module:line`` of every line of a module other than ``home`` that matches ``pattern``."""
    found = re.compile(pattern)
    return [f"{name}:{k}" for name, path in MODULES.items() if name != home
            for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1)
            if found.search(line)]


def test_the_coriolis_gain_is_computed_in_one_place():
    """``g a w`` is ``ModalModel.coriolis_gain``; no other module multiplies the coupling
    coefficient by an amplitude itself."""
    found = second_computations(r"\.g \* [A-Za-z_][A-Za-z_0-9]* \*",
                                "reduced_order.models.modal_model")
    assert not found, found


#: a communication step computed from a drive frequency: ``1 / (N f)`` with N the steps per
#: period (a name or the literal 32), a drive period over ``N``, or a step checked against
#: ``N f``
STEP_COMPUTATION = (r"1(?:\.0)? / \((?:int\()?(?:\w+\.)*(?:steps_per_period|STEPS_PER_DRIVE_PERIOD"
                    r"|32)\b\)? \*"
                    r"|/ (?:int\()?(?:\w+\.)*(?:steps_per_period|STEPS_PER_DRIVE_PERIOD)\b"
                    r"|\bstep \* (?:\w+\.)*steps_per_period\b")


def test_the_communication_step_is_computed_in_one_place():
    """``h = 1 / (N f_D)`` is ``reduced_order.models.modal_model.communication_step`` (and
    ``ModalModel.communication_step`` at the frequency the drive loop locks to); no other module
    divides by the steps per period itself."""
    found = second_computations(STEP_COMPUTATION, "reduced_order.models.modal_model")
    assert not found, found


#: GyroSensor's drive demodulator filter parameters given a value (a dict entry or a keyword)
SENSOR_MAPPING = r"\bdrive_lpf_(?:cutoff|order)[\"']?(?::|=(?!=))"


def test_the_sensor_electronics_are_mapped_in_one_place():
    """The electronics FMUs' parameters become GyroSensor.fmu's in
    ``reduced_order.models.sensor.gyro_sensor_parameters``, and GyroSensor's become the sensor
    model's electronics in ``SensorElectronics.from_parameters``; no other module assigns the
    drive demodulator filter's parameters under GyroSensor's names."""
    found = second_computations(SENSOR_MAPPING, "reduced_order.models.sensor")
    assert not found, found


#: a wire of the three-unit loop written out, an output to the input of the same name:
#: ``(("drive", "torque_1"), ("plant", "torque_1"))`` or ``("drive::torque_1", "gyro::torque_1")``
WIRE = (r"\(\([\"'](?:table|plant|gyro|drive|sense)[\"'], [\"'](\w+)[\"']\), "
        r"\([\"'](?:plant|gyro|drive|sense)[\"'], [\"']\1[\"']\)"
        r"|[\"'](?:plant|gyro|drive|sense)::(\w+)[\"'], [\"'](?:plant|gyro|drive|sense)::\2[\"']")


def test_the_loop_is_wired_in_one_place():
    """The plant, drive and sense electronics are connected by
    ``system_examples.closed_loop.CONNECTIONS``; no other module writes out a wire."""
    found = second_computations(WIRE, "system_examples.closed_loop")
    assert not found, found


def _importer_wires(path: Path) -> set[tuple[tuple[str, str], tuple[str, str]]]:
    """The ``WIRES`` of an importer script, as ``((unit, output), (unit, input))`` with the
    plant named as in ``CONNECTIONS``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    (value,) = [node.value for node in tree.body if isinstance(node, ast.Assign)
                and [getattr(t, "id", None) for t in node.targets] == ["WIRES"]]

    def end(x) -> tuple[str, str]:
        unit, name = x.split("::") if isinstance(x, str) else x
        return ("plant" if unit == "gyro" else unit, name)

    return {(end(src), end(dst)) for src, dst in ast.literal_eval(value)}


@pytest.mark.parametrize("script", ["libcosim_loop.py", "ecos_loop.py"])
def test_the_importer_scripts_wire_the_loop_as_the_master(script):
    """The importer scripts under ``docs/importers`` run without the project installed, so they
    write their wires out: they are ``CONNECTIONS`` with open-loop sense (no rebalance
    torques) and the rate a start value instead of the rate table's wires."""
    from system_examples.closed_loop import CONNECTIONS

    expected = {(src, dst) for src, dst in CONNECTIONS
                if src[0] != "table" and not (src[0] == "sense" and dst[0] == "plant")}
    assert _importer_wires(ROOT / "docs" / "importers" / script) == expected


@pytest.mark.parametrize("pattern, line, found", [
    (STEP_COMPUTATION, "h = 1.0 / (STEPS_PER_DRIVE_PERIOD * f_drive)", True),
    (STEP_COMPUTATION, "h = 1.0 / (int(steps_per_period) * f_drive)", True),
    (STEP_COMPUTATION, "h = 1.0 / (exp.steps_per_period * f_drive)", True),
    (STEP_COMPUTATION, "h = 1.0 / (32 * f_d)", True),
    (STEP_COMPUTATION, "h = T_drive / steps_per_period", True),
    (STEP_COMPUTATION, "if abs(design.step * exp.steps_per_period * f - 1.0) > 1e-9:", True),
    (STEP_COMPUTATION, "h = communication_step(f_drive, exp.steps_per_period)", False),
    (STEP_COMPUTATION, "dt = 1.0 / (SUBSTEPS_PER_DRIVE_PERIOD * f)", False),
    (STEP_COMPUTATION, "``h = 1 / (steps_per_period f_drive)``", False),
    (SENSOR_MAPPING, '"drive_lpf_cutoff": drive["lpf_cutoff"],', True),
    (SENSOR_MAPPING, "drive_lpf_order=self.drive_lpf_order)", True),
    (SENSOR_MAPPING, 'Signal("drive_lpf_cutoff", "Hz", "cut-off")', False),
    (WIRE, '(("sense", "torque_2"), ("plant", "torque_2")),', True),
    (WIRE, '("drive::f_est", "sense::f_est")', True),
    (WIRE, 'for unit, name in (("gyro", "MemsGyro"), ("drive", "DriveElectronics")):', False),
])
def test_the_patterns_find_a_second_computation(pattern, line, found):
    """The checker itself: the forms each derived value has been written in."""
    assert bool(re.search(pattern, line)) == found
