"""Build the project's FMUs: FMI 2.0 co-simulation archives around a Python slave class.

:func:`build_fmu` writes ``modelDescription.xml`` from the slave's declarations
(:mod:`fmu_src.model_description`), puts an FMI binary into ``binaries/`` and the slave module with
everything it imports into ``resources/``. The binary is the project's own (default;
:mod:`fmu_src.runtime`, compiled from C source, ``linux64``) or pythonfmu's (``runtime=
"pythonfmu"``: packed by pythonfmu's builder, its ``linux64`` and ``win64`` binaries).

A slave script imports the project by its canonical names (``from reduced_order.models.plant
import Plant``, ``from fmu_src.slave_base import GyroSlaveBase``) and pythonfmu as itself, so it
runs in the source tree. The modules it needs are found from its imports, and from theirs
(:func:`vendored_modules`), and copied into ``resources/``.

Module naming: inside a Python importer all FMUs share one interpreter and one
``sys.modules``, and a module name that is already imported is not imported again, so two FMUs
whose modules share a name would clash. Therefore

* the slave script ships under a module name that carries a digest of the script, of everything
  vendored with it and of the runtime (``null_slave_1a2b3c4d5e``); the same digest gives the
  GUID;
* the vendored modules go in as packages with names unique to the FMU and version, made by
  :func:`vendor_package` (``memsgyro_model_<version>`` for ``reduced_order``,
  ``memsgyro_base_<version>`` for ``fmu_src``, ``memsgyro_pythonfmu_<version>`` for
  pythonfmu), and every import of them is rewritten to those names. With pythonfmu's binary,
  pythonfmu stays ``pythonfmu``: its builder ships its own copy, and its binary looks the slave
  class up by the name of its base class.

The build imports the staged slave once in this process to read its declarations; ``sys.path``
and ``sys.modules`` are restored afterwards.
"""

from __future__ import annotations

import ast
import contextlib
import hashlib
import importlib
import importlib.util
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

from reduced_order.files import write_bytes, write_whole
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
from .slave_base import PYTHONFMU_DESCRIPTION_FILE

__all__ = [
    "FMU_SRC_DIR",
    "REDUCED_ORDER_DIR",
    "PYTHONFMU_DIR",
    "VENDORED_PACKAGES",
    "RUNTIMES",
    "vendored_modules",
    "ALLOWED_IMPORTS",
    "NULL_SLAVE",
    "fmu_package_name",
    "vendor_package",
    "build_fmu",
    "build_null_fmu",
]

FMU_SRC_DIR = Path(__file__).resolve().parent
#: the physics package, whose numpy/scipy-only modules the FMUs vendor
REDUCED_ORDER_DIR = FMU_SRC_DIR.parent / "reduced_order"
#: pythonfmu's Python package (its slave base class ships inside every FMU)
PYTHONFMU_DIR = Path(importlib.util.find_spec("pythonfmu").origin).parent
#: the packages a slave script imports by their canonical names and the FMU vendors: name ->
#: (suffix of the vendored package's alias, source folder)
VENDORED_PACKAGES: dict[str, tuple[str, Path]] = {
    "reduced_order": ("model", REDUCED_ORDER_DIR),
    "fmu_src": ("base", FMU_SRC_DIR),
    "pythonfmu": ("pythonfmu", PYTHONFMU_DIR),
}
#: the FMI binaries an FMU can be packed with
RUNTIMES = ("project", "pythonfmu")
#: third-party top-level packages an FMU may import (besides the standard library)
ALLOWED_IMPORTS: frozenset[str] = frozenset({"numpy", "scipy"})
#: the do-nothing benchmark slave
NULL_SLAVE = FMU_SRC_DIR / "null_slave.py"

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
    aliases: Mapping[str, str] | None = None,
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
    aliases : mapping, optional
        Other packages the modules may import absolutely ``{name: vendored name}``; those
        imports are rewritten to the vendored names in the copies.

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
    aliases = dict(aliases or {})
    allowed = frozenset(allowed_imports) | set(aliases)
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
        source = src_root.joinpath(*parts).with_suffix(".py")
        pkg.joinpath(*parts).with_suffix(".py").write_text(
            _rewrite_aliases(source.read_text(encoding="utf-8"), source, aliases),
            encoding="utf-8")
    return pkg


def _module_file(root: Path, module: str) -> Path | None:
    """The file of dotted ``module`` below ``root`` (None: not a module file there)."""
    path = root.joinpath(*module.split(".")).with_suffix(".py") if module else None
    return path if path is not None and path.is_file() else None


def vendored_modules(slave_script: str | os.PathLike) -> dict[str, tuple[str, ...]]:
    """The modules of each of :data:`VENDORED_PACKAGES` that a slave script needs: those it
    imports, and those they import, relatively or absolutely, in turn.

    Parameters
    ----------
    slave_script : path
        The slave's Python file.

    Returns
    -------
    dict
        ``{package name: dotted modules below it}`` (sorted), for the packages it uses.

    Raises
    ------
    ValueError
        If an import names a package folder rather than a module of it.
    """
    found: dict[str, set[str]] = {}
    todo: list[tuple[Path, str | None, str]] = [(Path(slave_script), None, "")]
    while todo:
        path, owner, module_path = todo.pop()
        for lineno, level, module, names in _imports(path):
            if level:
                if owner is None:
                    continue  # the build refuses it
                root, target = owner, _resolve_relative(module_path, level, module)
            else:
                root, _, target = module.partition(".")
            if root not in VENDORED_PACKAGES or target is None:
                continue
            folder = VENDORED_PACKAGES[root][1]
            targets = ([target] if _module_file(folder, target)
                       else [f"{target}.{n}".lstrip(".") for n in names])
            for t in targets:
                file = _module_file(folder, t)
                if file is None:
                    raise ValueError(f"{path.name}:{lineno}: {root}.{t} is not a module file "
                                     "(import the module, not its package)")
                if t not in found.setdefault(root, set()):
                    found[root].add(t)
                    todo.append((file, root, t))
    return {root: tuple(sorted(mods)) for root, mods in found.items()}


def vendor_imports(slave_script: str | os.PathLike, alias: str, dest: str | os.PathLike,
                   runtime: str = "project") -> tuple[list[Path], dict[str, str]]:
    """Vendor what a slave script imports (:func:`vendored_modules`) for one FMU.

    Parameters
    ----------
    slave_script : path
        The slave's Python file.
    alias : str
        The FMU's short name: ``reduced_order`` becomes ``<alias>_model_<version>``,
        ``fmu_src`` ``<alias>_base_<version>``, pythonfmu ``<alias>_pythonfmu_<version>``
        (:func:`fmu_package_name`).
    dest : path
        Folder in which the packages are created.
    runtime : str
        One of :data:`RUNTIMES`; with ``"pythonfmu"`` pythonfmu is not vendored here (its
        builder ships it as ``pythonfmu``).

    Returns
    -------
    (list of Path, dict)
        The package folders and ``{canonical name: vendored name}``.
    """
    modules = vendored_modules(slave_script)
    aliases = {root: fmu_package_name(f"{alias}_{VENDORED_PACKAGES[root][0]}")
               for root in modules}
    if runtime == "pythonfmu" and modules.pop("pythonfmu", None) is not None:
        aliases["pythonfmu"] = "pythonfmu"
    packages = [vendor_package(VENDORED_PACKAGES[root][1], mods,
                               f"{alias}_{VENDORED_PACKAGES[root][0]}", dest, aliases=aliases)
                for root, mods in modules.items()]
    return packages, aliases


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
    resources: Sequence[str | os.PathLike] = (),
    *,
    alias: str,
    runtime: str = "project",
    module_name: str | None = None,
    allowed_imports: Iterable[str] = ALLOWED_IMPORTS,
    documentation: str | os.PathLike | None = None,
) -> Path:
    """Build an FMI 2.0 co-simulation FMU around one slave class.

    Parameters
    ----------
    slave_script : path
        Python file defining one :class:`~fmu_src.slave_base.GyroSlaveBase` subclass. It may
        import the standard library, ``allowed_imports``, pythonfmu and the modules of the
        project (:data:`VENDORED_PACKAGES`; vendored by :func:`vendor_imports`).
    out_dir : path
        Directory for the FMU, named ``<ClassName>.fmu`` (created if missing). The FMU is
        packed under a new temporary name there and renamed into place: an FMU of that name is
        replaced (a symbolic link too, never written through), and an interrupted build leaves
        the previous one.
    resources : sequence of path
        Extra data files or directories copied into ``resources/``.
    alias : str
        The FMU's short name, from which the vendored packages are named (unique per FMU).
    runtime : str
        The FMI binary, one of :data:`RUNTIMES`: ``"project"`` (default, the project's runtime)
        or ``"pythonfmu"`` (pythonfmu's builder and binary).
    module_name : str, optional
        Module name of the slave inside the FMU; default ``<script stem>_<digest>``, where the
        digest covers the script, the vendored modules, the resources and the runtime.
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
        On a forbidden import, a clashing name, bad variable metadata or units, a slave
        without a ``default_experiment`` or an unknown runtime.
    RuntimeError
        If the runtime cannot be compiled (no C compiler or headers).
    """
    if runtime not in RUNTIMES:
        raise ValueError(f"runtime must be one of {', '.join(RUNTIMES)} (got {runtime!r})")
    script = Path(slave_script).resolve()
    out_dir = Path(out_dir).resolve()
    res = [Path(r).resolve() for r in resources]
    for r in res:
        if not r.exists():
            raise ValueError(f"resource {r} does not exist")
    allowed = frozenset(allowed_imports) | set(VENDORED_PACKAGES)
    for lineno, level, module, _ in _imports(script):
        if level:
            raise ValueError(f"{script.name}:{lineno}: a slave script cannot use relative imports")
        _check_absolute(script, lineno, module, allowed)

    with tempfile.TemporaryDirectory(prefix="fmu_stage_") as tmp:
        pkgs, aliases = vendor_imports(script, alias, Path(tmp) / "vendored", runtime)
        runtime_files = (sorted(RUNTIME_DIR.glob("*.[ch]")) + [RUNTIME_DIR / BOOTSTRAP_FILE,
                                                               RUNTIME_DIR / PROBE_FILE]
                         if runtime == "project" else [PYTHONFMU_DIR])
        digest = _content_digest([script, *pkgs, *res, *runtime_files])
        module_name = module_name or f"{script.stem}_{digest[:10]}"
        _check_valid_name(module_name, "module name")
        provided = {p.name for p in pkgs} | {r.stem for r in res if r.suffix == ".py"}
        shipped = [module_name, *provided, *(r.name for r in res), BOOTSTRAP_FILE,
                   SLAVE_SPEC_FILE, CONFIG_FILE, PROBE_FILE, PYTHONFMU_DESCRIPTION_FILE]
        if len(set(shipped)) != len(shipped):
            raise ValueError(f"names clash inside resources/: {shipped}")
        guid = "{" + str(uuid.UUID(digest[:32])) + "}"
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
        if runtime == "pythonfmu":
            with staged_script.open("a", encoding="utf-8") as f:
                f.write(PYTHONFMU_NAMESPACE_HOLD.format(base=aliases["fmu_src"]))
            return _pack_with_pythonfmu(stage, staged_script, [module_name, *provided], xml,
                                        out_dir, documentation)
        binaries = compile_runtime()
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


#: appended to a slave script packed with pythonfmu: each run of the script's code holds one
#: more reference to its namespace (:data:`fmu_src.slave_base.PYTHONFMU_HELD_NAMESPACES`), the one
#: pythonfmu 0.7.0's binary releases each time it instantiates the slave; without it a slave
#: module with few functions of its own is freed at the second instantiation in a process
PYTHONFMU_NAMESPACE_HOLD = ("\n\n__import__('{base}.slave_base', fromlist=['_'])"
                            ".PYTHONFMU_HELD_NAMESPACES.append(globals())\n")
#: what pythonfmu's binary can do, set on ``<CoSimulation>`` by its builder (no input
#: derivatives; the FMU state through the slave's own serialisation)
PYTHONFMU_CAPABILITIES = {
    "needsExecutionTool": True, "canHandleVariableCommunicationStepSize": True,
    "canInterpolateInputs": False, "canBeInstantiatedOnlyOncePerProcess": False,
    "canGetAndSetFMUstate": True, "canSerializeFMUstate": True,
}


def _pack_with_pythonfmu(stage: Path, script: Path, modules: Sequence[str], xml: bytes,
                         out_dir: Path, documentation: str | os.PathLike | None) -> Path:
    """Pack a staged slave with pythonfmu's builder: its binaries, its own copy of pythonfmu,
    the project's modelDescription (:meth:`~fmu_src.slave_base.GyroSlaveBase.to_xml`)."""
    from pythonfmu import FmuBuilder

    (stage / PYTHONFMU_DESCRIPTION_FILE).write_bytes(xml)
    files = [f for f in stage.iterdir() if f != script]
    with tempfile.TemporaryDirectory(prefix="pythonfmu_out_") as out, \
            _isolated_imports(stage, modules):
        built = FmuBuilder.build_FMU(script, dest=out, project_files=files,
                                     documentation_folder=documentation,
                                     **PYTHONFMU_CAPABILITIES)
        return write_bytes(out_dir / built.name, built.read_bytes())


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
    return build_fmu(NULL_SLAVE, out_dir, alias="nullgyro")
