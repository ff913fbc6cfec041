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
"""

from __future__ import annotations

import ast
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


def test_fmu_vendored_modules_need_only_numpy_and_scipy():
    """What goes into the FMUs runs where only numpy and scipy are installed."""
    from fmu_src.build import MEMS_GYRO_MODEL_MODULES
    from fmu_src.electronics_build import ELECTRONICS_MODULES

    allowed = {"numpy", "scipy"} | set(sys.stdlib_module_names)
    for mod in {*MEMS_GYRO_MODEL_MODULES, *ELECTRONICS_MODULES}:
        path = MODULES[f"reduced_order.{mod}"]
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module] if isinstance(node, ast.ImportFrom) and not node.level else [])
            for name in names:
                assert name.split(".")[0] in allowed, f"{path.name}: import {name}"


def test_the_coriolis_gain_is_computed_in_one_place():
    """``g a w`` is ``ModalModel.coriolis_gain``; no other module multiplies the coupling
    coefficient by an amplitude itself."""
    import re

    product = re.compile(r"\.g \* [A-Za-z_][A-Za-z_0-9]* \*")
    found = [f"{name}:{k}" for name, path in MODULES.items()
             if name != "reduced_order.models.modal_model"
             for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1)
             if product.search(line)]
    assert not found, found
