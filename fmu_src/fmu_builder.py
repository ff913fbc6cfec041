"""Build the project's FMUs: FMI 2.0 co-simulation archives around a Python slave class.

:func:`build_fmu` writes ``modelDescription.xml`` from the slave's declarations
(:mod:`fmu_src.model_description`), puts the project's own FMI binary into ``binaries/linux64/``
(:mod:`fmu_src.runtime`, compiled from C source) and the slave module with everything it imports
into ``resources/``.

Module naming: inside a Python importer all FMUs share one interpreter and one
``sys.modules``, and a module name that is already imported is not imported again, so two FMUs
whose modules share a name would clash. Therefore

* the slave script ships under a module name that carries a digest of the script, of everything
  vendored with it and of the runtime (``null_slave_1a2b3c4d5e``); the same digest gives the
  GUID;
* helper code goes in as packages with names unique to the FMU and version, made by
  :func:`vendor_package` (``memsgyro_model_0_1_0``); the slave script imports them by their
  alias (``memsgyro_model``) and :func:`build_fmu` rewrites those imports.
  :func:`vendor_base` vendors :mod:`fmu_src.slave_base` the same way.

The build imports the staged slave once in this process to read its declarations; ``sys.path``
and ``sys.modules`` are restored afterwards.
"""

from __future__ import annotations

import ast
import contextlib
import hashlib
import importlib
import json
import os
import shutil
import sys
import tempfile
import uuid
import zipfile
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from reduced_order.files import write_whole
from reduced_order.version import __version__

from .model_description import model_description
from .runtime import (
    BOOTSTRAP_FILE,
    BRIDGE_FILE,
    CONFIG_FILE,
    PROBE_FILE,
    RUNTIME_DIR,
    SLAVE_SPEC_FILE,
    compile_runtime,
    python_config_text,
)

__all__ = [
    "FMU_SRC_DIR",
    "REDUCED_ORDER_DIR",
    "BASE_MODULES",
    "ALLOWED_IMPORTS",
    "NULL_SLAVE",
    "NULL_PACKAGES",
    "fmu_package_name",
    "vendor_package",
    "vendor_base",
    "build_fmu",
    "build_null_fmu",
]

FMU_SRC_DIR = Path(__file__).resolve().parent
#: the physics package, whose numpy/scipy-only modules the FMUs vendor
REDUCED_ORDER_DIR = FMU_SRC_DIR.parent / "reduced_order"
#: modules of this package that a slave needs inside its FMU
BASE_MODULES: tuple[str, ...] = ("slave_base",)
#: third-party top-level packages an FMU may import (besides the standard library)
ALLOWED_IMPORTS: frozenset[str] = frozenset({"numpy", "scipy"})
#: the do-nothing benchmark slave and the aliases of the packages it imports
NULL_SLAVE = FMU_SRC_DIR / "null_slave.py"
NULL_PACKAGES = ("nullgyro_base", "nullgyro_model")

#: the platform folder of the binaries (the only platform built here)
PLATFORM = "linux64"
_IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", "*.pyo")


# ---------------------------------------------------------------------------------- imports
def _imports(path: Path) -> Iterator[tuple[int, int, str, tuple[str, ...]]]:
    """Yield ``(lineno, level, module, names)`` for every import statement in a file."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, 0, alias.name, ()
        elif isinstance(node, ast.ImportFrom):
            yield node.lineno, node.level, node.module or "", tuple(a.name for a in node.names)


def _check_absolute(path: Path, lineno: int, module: str, allowed: Iterable[str]) -> None:
    top = module.split(".")[0]
    if top in sys.stdlib_module_names or top in allowed:
        return
    raise ValueError(f"{path.name}:{lineno}: 'import {module}' is neither the standard library nor "
                     f"one of {sorted(allowed)}; vendor it with vendor_package()")


def _check_valid_name(name: str, what: str) -> None:
    if not name.isidentifier() or name in sys.stdlib_module_names or name in ALLOWED_IMPORTS:
        raise ValueError(f"{what} {name!r} must be an identifier that is not a standard or "
                         "third-party module name")


# ---------------------------------------------------------------------------------- vendoring
def fmu_package_name(alias: str) -> str:
    """The name under which package ``alias`` ships inside an FMU: ``<alias>_<version>``.

    Slave scripts import the alias (``from memsgyro_model.models.stepper import ...``);
    :func:`build_fmu` rewrites those imports to this name, which carries the package version
    (:data:`reduced_order.version.__version__`), so FMUs of different versions load side by side.

    Parameters
    ----------
    alias : str
        Package name the slave script imports (``"memsgyro_model"``).

    Returns
    -------
    str
        ``<alias>_<version>``, the version's dots replaced by underscores.

    Examples
    --------
    >>> fmu_package_name("memsgyro_model") == "memsgyro_model_" + __version__.replace(".", "_")
    True
    """
    return f"{alias}_{__version__.replace('.', '_')}"


def _resolve_relative(module_path: str, level: int, module: str) -> str | None:
    """Dotted target of ``from <level dots><module> import`` in ``module_path`` (None: beyond)."""
    package = module_path.split(".")[:-1]
    if level - 1 > len(package):
        return None
    base = package[: len(package) - (level - 1)]
    return ".".join(base + ([module] if module else []))


def vendor_package(
    src_root: str | os.PathLike,
    modules: Sequence[str],
    alias: str,
    dest: str | os.PathLike | None = None,
    *,
    allowed_imports: Iterable[str] = ALLOWED_IMPORTS,
) -> Path:
    """Copy selected modules, keeping their sub-package layout, into a package unique to one FMU.

    Parameters
    ----------
    src_root : path
        Directory of the source package (e.g. ``reduced_order/``).
    modules : sequence of str
        Dotted module paths below ``src_root`` (``["signals", "physics.design"]``). Among
        themselves they may import only relatively (``from ..signals import Signal``); otherwise
        only the standard library and ``allowed_imports``. Sub-packages get an empty
        ``__init__.py`` (the source's ``__init__`` is not vendored).
    alias : str
        Name the slave script imports; the package is called :func:`fmu_package_name` ``(alias)``.
    dest : path, optional
        Directory in which the package directory is created (default: a new temporary
        directory, left for the caller to delete).
    allowed_imports : iterable of str
        Third-party top-level packages the modules may import.

    Returns
    -------
    pathlib.Path
        The package directory ``dest/<alias>_<version>``.

    Raises
    ------
    ValueError
        If a module is missing, imports a project module absolutely, imports a module that is
        not selected, or imports a package outside ``allowed_imports``.
    """
    src_root = Path(src_root)
    new_name = fmu_package_name(alias)
    _check_valid_name(new_name, "package name")
    allowed = frozenset(allowed_imports)
    selected = list(dict.fromkeys(modules))
    for mod in selected:
        path = src_root.joinpath(*mod.split(".")).with_suffix(".py")
        if mod.split(".")[-1] == "__init__" or not path.is_file():
            raise ValueError(f"module {mod!r} not found in {src_root} (packages are not vendored)")
        for lineno, level, module, names in _imports(path):
            if level == 0:
                _check_absolute(path, lineno, module, allowed)
                continue
            target = _resolve_relative(mod, level, module)
            if target is None:
                raise ValueError(f"{path.name}:{lineno}: relative import beyond the package")
            targets = [target] if module else [f"{target}.{n}".lstrip(".") for n in names]
            for t in targets:
                if t not in selected:
                    raise ValueError(f"{path.name}:{lineno}: imports {t!r}, which is not among "
                                     f"the vendored modules {selected}")
    parent = Path(dest) if dest is not None else Path(tempfile.mkdtemp(prefix="fmu_vendor_"))
    pkg = parent / new_name
    if pkg.exists():
        raise FileExistsError(f"{pkg} already exists")
    for mod in selected:
        parts = mod.split(".")
        for depth in range(len(parts)):
            folder = pkg.joinpath(*parts[:depth])
            folder.mkdir(parents=True, exist_ok=True)
            init = folder / "__init__.py"
            if not init.exists():
                init.write_text(f'"""Vendored from {src_root.name}/ for one FMU (generated)."""\n',
                                encoding="utf-8")
        shutil.copy2(src_root.joinpath(*parts).with_suffix(".py"),
                     pkg.joinpath(*parts).with_suffix(".py"))
    return pkg


def vendor_base(alias: str, dest: str | os.PathLike | None = None) -> Path:
    """Vendor :data:`BASE_MODULES` (``slave_base``) as package ``alias``.

    The slave script then imports ``from <alias>.slave_base import GyroSlaveBase, Var``.

    Parameters
    ----------
    alias : str
        Name the slave script imports; see :func:`vendor_package`.
    dest : path, optional
        Directory in which the package directory is created (default: a new temporary
        directory, left for the caller to delete).

    Returns
    -------
    pathlib.Path
        The package directory ``dest/<alias>_<version>``.
    """
    return vendor_package(FMU_SRC_DIR, BASE_MODULES, alias, dest)


def _rewrite_aliases(source: str, path: Path, aliases: Mapping[str, str]) -> str:
    """``source`` with every absolute import of an alias renamed to its FMU package name."""
    lines = source.splitlines(keepends=True)
    for lineno, level, module, _names in _imports(path):
        top = module.split(".")[0]
        if level == 0 and top in aliases:
            line = lines[lineno - 1]
            for keyword in ("from ", "import "):
                old = f"{keyword}{top}"
                if old + "." in line or old + " " in line:
                    lines[lineno - 1] = line.replace(old, f"{keyword}{aliases[top]}", 1)
                    break
    return "".join(lines)


# ---------------------------------------------------------------------------------- building
def _files_of(path: Path) -> list[Path]:
    if path.is_file():
        return [path]
    return sorted(p for p in path.rglob("*")
                  if p.is_file() and "__pycache__" not in p.parts
                  and p.suffix not in (".pyc", ".pyo"))


def _content_digest(paths: Iterable[Path]) -> str:
    h = hashlib.sha256(f"mems-gyro-fmu {__version__}".encode())
    for top in paths:
        for f in _files_of(top):
            rel = f.name if top.is_file() else f"{top.name}/{f.relative_to(top).as_posix()}"
            h.update(rel.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


@contextlib.contextmanager
def _isolated_imports(stage: Path, names: Iterable[str]) -> Iterator[None]:
    """Import ``names`` from ``stage`` only; afterwards restore sys.path and sys.modules."""
    names = tuple(names)

    def ours(mod: str) -> bool:
        return any(mod == n or mod.startswith(n + ".") for n in names)

    saved_path = list(sys.path)
    saved_modules = {k: sys.modules.pop(k) for k in list(sys.modules) if ours(k)}
    saved_bytecode = sys.dont_write_bytecode
    sys.dont_write_bytecode = True
    sys.path.insert(0, str(stage))
    importlib.invalidate_caches()
    try:
        yield
    finally:
        for k in [k for k in sys.modules if ours(k)]:
            del sys.modules[k]
        sys.modules.update(saved_modules)
        sys.path[:] = saved_path
        sys.dont_write_bytecode = saved_bytecode
        importlib.invalidate_caches()


def _slave_class(module: Any) -> type:
    """The one slave class defined in a slave module (it has ``variables``)."""
    found = [obj for obj in vars(module).values()
             if isinstance(obj, type) and obj.__module__ == module.__name__
             and getattr(obj, "variables", None)]
    if len(found) != 1:
        raise ValueError(f"{module.__name__} must define exactly one slave class "
                         f"(found {[c.__name__ for c in found]})")
    return found[0]


def build_fmu(
    slave_script: str | os.PathLike,
    out_dir: str | os.PathLike,
    packages: Sequence[str | os.PathLike] = (),
    resources: Sequence[str | os.PathLike] = (),
    *,
    module_name: str | None = None,
    allowed_imports: Iterable[str] = ALLOWED_IMPORTS,
    documentation: str | os.PathLike | None = None,
) -> Path:
    """Build an FMI 2.0 co-simulation FMU around one slave class.

    Parameters
    ----------
    slave_script : path
        Python file defining one :class:`~fmu_src.slave_base.GyroSlaveBase` subclass. It may
        import only the standard library, ``allowed_imports`` and the ``packages``.
    out_dir : path
        Directory for the FMU, named ``<ClassName>.fmu`` (created if missing). The FMU is
        packed under a new temporary name there and renamed into place: an FMU of that name is
        replaced (a symbolic link too, never written through), and an interrupted build leaves
        the previous one.
    packages : sequence of path
        Package directories to ship in ``resources/`` (from :func:`vendor_package` /
        :func:`vendor_base`); their names must be unique to this FMU.
    resources : sequence of path
        Extra data files or directories copied into ``resources/``.
    module_name : str, optional
        Module name of the slave inside the FMU; default ``<script stem>_<digest>``, where the
        digest covers the script, the packages, the resources and the runtime sources.
    allowed_imports : iterable of str
        Third-party top-level packages the slave script may import.
    documentation : path, optional
        Folder copied to the FMU's ``documentation/``.

    Returns
    -------
    pathlib.Path
        Path of the written FMU.

    Raises
    ------
    ValueError
        On a forbidden import, a clashing name, bad variable metadata or units, or a slave
        without a ``default_experiment``.
    RuntimeError
        If the runtime cannot be compiled (no C compiler or headers).
    """
    script = Path(slave_script).resolve()
    out_dir = Path(out_dir).resolve()
    pkgs = [Path(p).resolve() for p in packages]
    res = [Path(r).resolve() for r in resources]
    for p in pkgs:
        if not (p / "__init__.py").is_file():
            raise ValueError(f"{p} is not a package directory (no __init__.py)")
        _check_valid_name(p.name, "package name")
    for r in res:
        if not r.exists():
            raise ValueError(f"resource {r} does not exist")
    runtime_sources = sorted(RUNTIME_DIR.glob("*.[ch]")) + [RUNTIME_DIR / BOOTSTRAP_FILE,
                                                             RUNTIME_DIR / PROBE_FILE]
    digest = _content_digest([script, *pkgs, *res, *runtime_sources])
    module_name = module_name or f"{script.stem}_{digest[:10]}"
    _check_valid_name(module_name, "module name")
    provided = {p.name for p in pkgs} | {r.stem for r in res if r.suffix == ".py"}
    aliases = {p.name.removesuffix(fmu_package_name("")): p.name for p in pkgs
               if p.name.endswith(fmu_package_name(""))}
    shipped = [module_name, *provided, *(r.name for r in res), BOOTSTRAP_FILE, SLAVE_SPEC_FILE,
               CONFIG_FILE, PROBE_FILE]
    if len(set(shipped)) != len(shipped):
        raise ValueError(f"names clash inside resources/: {shipped}")
    allowed = frozenset(allowed_imports) | provided | set(aliases)
    for lineno, level, module, _ in _imports(script):
        if level:
            raise ValueError(f"{script.name}:{lineno}: a slave script cannot use relative imports")
        _check_absolute(script, lineno, module, allowed)
    binaries = compile_runtime()
    guid = "{" + str(uuid.UUID(digest[:32])) + "}"

    with tempfile.TemporaryDirectory(prefix="fmu_stage_") as tmp:
        stage = Path(tmp) / "resources"
        stage.mkdir()
        staged_script = stage / f"{module_name}.py"
        staged_script.write_text(_rewrite_aliases(script.read_text(encoding="utf-8"), script,
                                                  aliases), encoding="utf-8")
        for src in [*pkgs, *res]:
            if src.is_dir():
                shutil.copytree(src, stage / src.name, ignore=_IGNORE)
            else:
                shutil.copy2(src, stage / src.name)
        with _isolated_imports(stage, [module_name, *provided]):
            slave_class = _slave_class(importlib.import_module(module_name))
            identifier = slave_class.__name__
            xml = model_description(slave_class, identifier, guid)
        shutil.copy2(RUNTIME_DIR / BOOTSTRAP_FILE, stage / BOOTSTRAP_FILE)
        shutil.copy2(RUNTIME_DIR / PROBE_FILE, stage / PROBE_FILE)  # run by the binary
        (stage / SLAVE_SPEC_FILE).write_text(json.dumps(
            {"module": module_name, "class": identifier, "guid": guid}, indent=1))
        (stage / CONFIG_FILE).write_text(python_config_text())
        members: list[tuple[str, Path]] = [
            (f"binaries/{PLATFORM}/{identifier}.so", binaries.loader),
            (f"binaries/{PLATFORM}/{BRIDGE_FILE}", binaries.bridge),
            *((f"resources/{f.relative_to(stage).as_posix()}", f) for f in _files_of(stage)),
        ]
        if documentation is not None:
            doc = Path(documentation)
            members += [(f"documentation/{f.relative_to(doc).as_posix()}", f)
                        for f in _files_of(doc)]

        def pack(f: Any) -> None:
            with zipfile.ZipFile(f, "w", zipfile.ZIP_DEFLATED) as z:
                z.writestr("modelDescription.xml", xml)
                for name, path in members:
                    z.write(path, name)

        dest = write_whole(out_dir / f"{identifier}.fmu", pack)
    return dest


def build_null_fmu(out_dir: str | os.PathLike) -> Path:
    """Build ``NullGyro.fmu``, the do-nothing benchmark baseline (:mod:`fmu_src.null_slave`).

    Parameters
    ----------
    out_dir : path
        Directory for the FMU.

    Returns
    -------
    pathlib.Path
        Path of ``NullGyro.fmu``.
    """
    with tempfile.TemporaryDirectory(prefix="fmu_vendor_") as tmp:
        base = vendor_base(NULL_PACKAGES[0], tmp)
        model = vendor_package(REDUCED_ORDER_DIR, ("signals", "version", "constants"),
                               NULL_PACKAGES[1], tmp)
        return build_fmu(NULL_SLAVE, out_dir, packages=[base, model])
