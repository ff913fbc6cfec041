"""Docstrings of the public API (in the style of python-control's
``control/tests/docstrings_test.py``) and the doctests of ``reduced_order``.

The public API is every name in ``__all__`` of every module under ``reduced_order/`` and of the
modules in ``EXTRA_MODULES``. Each public function, class and public method (defined in the
class itself, not inherited) needs a docstring, and every parameter of its signature -- except
``self``/``cls`` and ``*args``/``**kwargs`` -- must be documented in a numpydoc ``Parameters``
(or ``Other Parameters``) section. Combined entries ``a, b : float`` document both names. A
class's constructor parameters may be documented in the class docstring (numpydoc style;
``Attributes`` counts too, for dataclass fields) or in ``__init__``'s docstring. A name
re-exported by several modules is checked once, under the module that defines it. Properties
need a docstring only. A method without a docstring that overrides a documented method of one of
our base classes (same name, same parameters) inherits its documentation, as Sphinx's autodoc
does.
"""

from __future__ import annotations

import doctest
import importlib
import inspect
import pkgutil
import re

import pytest

import reduced_order

EXTRA_MODULES = ("fmu_src.build", "fmu_src.fmu_builder", "system_examples.closed_loop",
                 "system_examples.experiment", "system_examples.demo", "system_examples.profiles",
                 "system_examples.results", "system_examples.report", "system_examples.jsonio",
                 "system_examples.units", "system_examples.loop_analysis")
OUR_PACKAGES = ("reduced_order", "fmu_src", "system_examples")


def reduced_order_modules() -> list[str]:
    return ["reduced_order"] + sorted(
        m.name for m in pkgutil.walk_packages(reduced_order.__path__, "reduced_order."))


def _ours(obj) -> bool:
    return (getattr(obj, "__module__", None) or "").split(".")[0] in OUR_PACKAGES


def public_objects() -> dict[str, object]:
    """``{"module.qualname": obj}`` of the public functions, classes and methods."""
    seen: dict[int, str] = {}
    out: dict[str, object] = {}
    for modname in reduced_order_modules() + list(EXTRA_MODULES):
        mod = importlib.import_module(modname)
        for name in getattr(mod, "__all__", ()):
            obj = getattr(mod, name)
            # (inspect.unwrap: functools.lru_cache and other wrappers keep the function)
            if not (inspect.isfunction(inspect.unwrap(obj)) or inspect.isclass(obj)) \
                    or not _ours(obj):
                continue  # constants, data, re-exported foreign objects
            if id(obj) in seen:
                continue
            key = f"{obj.__module__}.{obj.__qualname__}"
            seen[id(obj)] = key
            out[key] = obj
            if inspect.isclass(obj):
                for mname, member in vars(obj).items():
                    if mname.startswith("_"):
                        continue
                    if isinstance(member, (staticmethod, classmethod)):
                        member = member.__func__
                    if inspect.isfunction(member) or isinstance(member, property):
                        out[f"{key}.{mname}"] = _documented_override(obj, mname, member)
    return out


def _documented_override(cls, name: str, member):
    """``member``, or the documented method of a base class it overrides unchanged in signature."""
    if member.__doc__ or not inspect.isfunction(member):
        return member
    for base in cls.__mro__[1:]:
        parent = vars(base).get(name)
        if (inspect.isfunction(parent) and parent.__doc__ and _ours(base)
                and inspect.signature(parent) == inspect.signature(member)):
            return parent
    return member


SECTION = re.compile(r"^(\S[^\n]*)\n-{3,}[ \t]*$", re.M)


def doc_sections(doc: str | None) -> dict[str, str]:
    """The numpydoc sections of ``doc``: ``{title: body}`` (``""``: the summary part)."""
    doc = inspect.cleandoc(doc or "")
    out, pos, title = {}, 0, ""
    for m in SECTION.finditer(doc):
        out[title] = doc[pos:m.start()]
        title, pos = m.group(1).strip(), m.end()
    out[title] = doc[pos:]
    return out


ENTRY = re.compile(r"^(\*{0,2}[A-Za-z_][\w]*(?:\s*,\s*\*{0,2}[A-Za-z_]\w*)*)\s*(?::.*)?$")


def documented_parameters(doc: str | None,
                          sections=("Parameters", "Other Parameters")) -> set[str]:
    """Names of the entries of the given numpydoc sections (``a, b : float`` gives a and b)."""
    names: set[str] = set()
    for title, body in doc_sections(doc).items():
        if title not in sections:
            continue
        for line in body.splitlines():
            if not line or line[0].isspace():
                continue  # descriptions are indented under their entry
            m = ENTRY.match(line.rstrip())
            if m:
                names.update(n.strip().lstrip("*") for n in m.group(1).split(","))
    return names


def signature_parameters(func) -> list[str]:
    try:
        sig = inspect.signature(func)
    except (TypeError, ValueError):
        return []
    return [p.name for p in sig.parameters.values()
            if p.name not in ("self", "cls")
            and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]


def test_numpydoc_parser():
    doc = """Summary.

    Parameters
    ----------
    a, b : float
        Two numbers.
    c
        No type.
    *args : tuple
        Ignored in the signature check anyway.

    Returns
    -------
    d : float
        Not a parameter.
    """
    assert documented_parameters(doc) == {"a", "b", "c", "args"}
    assert documented_parameters("Summary only.") == set()


PUBLIC = public_objects()


def test_the_public_api_is_found():
    assert len(PUBLIC) > 50
    assert "reduced_order.physics.presets.preset" in PUBLIC
    assert "fmu_src.build.build_all" in PUBLIC


@pytest.mark.parametrize("name", sorted(PUBLIC))
def test_public_docstring(name):
    obj = PUBLIC[name]
    doc = obj.__doc__ if not inspect.isclass(obj) else obj.__dict__.get("__doc__")
    assert doc and doc.strip(), f"{name}: no docstring"
    if isinstance(obj, property):
        return
    if inspect.isclass(obj):
        init = obj.__dict__.get("__init__")
        documented = documented_parameters(doc, ("Parameters", "Other Parameters", "Attributes"))
        if inspect.isfunction(init):
            documented |= documented_parameters(init.__doc__)
    else:
        documented = documented_parameters(doc)
    missing = [p for p in signature_parameters(obj) if p not in documented]
    assert not missing, f"{name}{inspect.signature(obj)}: parameters not documented: {missing}"


@pytest.mark.parametrize("modname", reduced_order_modules())
def test_doctests(modname):
    mod = importlib.import_module(modname)
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
                          verbose=False, report=True)
    assert res.failed == 0, f"{modname}: {res.failed} of {res.attempted} doctest examples failed"
