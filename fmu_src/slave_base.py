"""Base class for the project's pythonfmu co-simulation slaves.

A slave declares each FMI variable once, as a :class:`Var` in the class attribute
``variables``; :class:`GyroSlaveBase` registers them with pythonfmu, keeps the unit and
description metadata on the class for the builder (:mod:`fmu_src.fmu_builder`), saves the full
internal state in the FMU state, and guards every FMI entry point.

pythonfmu 0.7.0 behaviour this module designs around (measured on the shipped linux64 binary;
``tests/test_fmu_infra.py`` checks the consequences):

* A Python exception raised from any FMI call becomes ``fmi2Fatal``; the exception text is
  *not* forwarded (the log says "unknown error"), and the C wrapper then drops one reference to
  the slave instance, its class and its log queue. Later calls (``fmi2FreeInstance`` at the
  latest) use the freed objects and the host process segfaults. :meth:`GyroSlaveBase._fatal`
  therefore logs the reason first and pins one extra reference to each of the three before it
  raises, so an initialisation failure is reported and survived.
* There is no way for Python code to make ``fmi2ExitInitializationMode`` return ``fmi2Error``:
  it returns ``fmi2OK`` or, on an exception, ``fmi2Fatal``. Bad parameters give ``fmi2Fatal``.
* ``do_step`` returning a false value gives ``fmi2Discard`` (``fmi2LastSuccessfulTime`` stays at
  the step start); that is how non-finite inputs and failed steps are reported.
* Log messages reach the importer only when it turned debug logging on (``loggingOn`` at
  instantiation or ``fmi2SetDebugLogging``).
* The FMU state is the Python object returned by ``_get_fmu_state``; it is serialised with
  ``_fmu_state_to_bytes`` (JSON). This class puts every variable and the declared internal
  arrays in it, so a restore repeats the trajectory.
* The builder instantiates the class at build time and the wrapper re-executes the slave
  module's source at every instantiation: ``__init__`` and module-level code must be cheap
  and free of side effects.
* Every instantiation prepends the FMU's ``resources/`` to ``sys.path`` (never removed);
  ``__init__`` drops the repeats so that ``sys.path`` does not grow per instance.

This module imports only the standard library, numpy and pythonfmu: it is vendored into each
FMU under a package name unique to that FMU (:func:`fmu_src.fmu_builder.vendor_package`).
"""

from __future__ import annotations

import json
import math
import operator
import sys
import traceback
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from pythonfmu import (
    DefaultExperiment,
    Fmi2Causality,
    Fmi2Initial,
    Fmi2Slave,
    Fmi2Variability,
    Real,
)
from pythonfmu.enums import Fmi2Status

__all__ = [
    "Var",
    "declare",
    "AlgorithmSlave",
    "GyroSlaveBase",
    "ParameterError",
    "check_positive",
    "check_range",
    "DefaultExperiment",
]

_CAUSALITIES = ("parameter", "calculatedParameter", "input", "output", "local")
_DEFAULT_VARIABILITY = {
    "parameter": "fixed",
    "calculatedParameter": "fixed",
    "input": "continuous",
    "output": "continuous",
    "local": "continuous",
}
_STATE_FORMAT = 1

#: objects kept alive on purpose after a fatal error (see :meth:`GyroSlaveBase._fatal`)
_PINNED: list[Any] = []


class ParameterError(ValueError):
    """A parameter value is invalid; the message names the parameter.

    Parameters
    ----------
    name : str
        Name of the offending FMI parameter.
    reason : str
        What is wrong, e.g. ``"must be > 0"``.
    value : Any
        The offending value.
    """

    def __init__(self, name: str, reason: str, value: Any) -> None:
        super().__init__(f"parameter '{name}' {reason} (got {value!r})")
        self.name = name
        self.value = value


def check_positive(name: str, value: float) -> None:
    """Raise :class:`ParameterError` unless ``value`` is finite and > 0."""
    if not (math.isfinite(value) and value > 0.0):
        raise ParameterError(name, "must be a finite number > 0", value)


def check_range(
    name: str,
    value: float,
    lower: float = -math.inf,
    upper: float = math.inf,
    *,
    lower_open: bool = True,
    upper_open: bool = True,
) -> None:
    """Raise :class:`ParameterError` unless ``value`` lies in the given interval.

    Parameters
    ----------
    name : str
        Parameter name used in the message.
    value : float
        Value to check; non-finite values always fail.
    lower, upper : float
        Interval bounds.
    lower_open, upper_open : bool
        Whether the bound itself is excluded (default: open interval).
    """
    ok = math.isfinite(value)
    ok = ok and (value > lower if lower_open else value >= lower)
    ok = ok and (value < upper if upper_open else value <= upper)
    if not ok:
        lb = "(" if lower_open else "["
        ub = ")" if upper_open else "]"
        raise ParameterError(name, f"must lie in {lb}{lower!r}, {upper!r}{ub}", value)


@dataclass(frozen=True)
class Var:
    """Declaration of one FMI 2.0 Real variable.

    Parameters
    ----------
    name : str
        FMI name; a Python identifier not starting with ``_``.
    causality : str
        ``"parameter"``, ``"calculatedParameter"``, ``"input"``, ``"output"`` or ``"local"``.
    unit : str
        SI unit string (``"rad"``, ``"rad/s"``, ``"N.m"``, ``"m/s2"``, ``"1"``, ...).
    description : str
        One-line description written into modelDescription.xml.
    start : float, optional
        Start value; required for parameters and inputs, not allowed for calculated values.
    variability : str, optional
        FMI variability; default ``fixed`` for (calculated) parameters, else ``continuous``.
    array : str, optional
        Attribute path of the numpy array that holds the value (``"_x"``, or a dotted path
        such as ``"_drive.state"``); the value is ``array[index]``. Without it the value is
        the attribute ``name``.
    index : int, optional
        Index into ``array``.
    depends_on : tuple of str, optional
        Outputs only: the inputs the output depends on directly within a step (written to
        ``ModelStructure/Outputs``). ``()`` means no direct feedthrough; ``None`` (default)
        omits the attribute, which FMI reads as "depends on all inputs".
    initial : str, optional
        FMI ``initial`` attribute when it differs from the default of the causality.
    """

    name: str
    causality: str
    unit: str
    description: str
    start: float | None = None
    variability: str | None = None
    array: str | None = None
    index: int | None = None
    depends_on: tuple[str, ...] | None = None
    initial: str | None = None

    @property
    def fmi_variability(self) -> str:
        """The effective FMI variability."""
        return self.variability or _DEFAULT_VARIABILITY[self.causality]

    def check(self) -> None:
        """Raise ``TypeError``/``ValueError`` if the declaration is inconsistent."""
        if not (isinstance(self.name, str) and self.name.isidentifier()
                and not self.name.startswith("_")):
            raise ValueError(f"variable name {self.name!r} must be an identifier "
                             "not starting with '_'")
        if self.causality not in _CAUSALITIES:
            raise ValueError(f"variable {self.name!r}: unknown causality {self.causality!r}")
        if not isinstance(self.unit, str) or not self.unit:
            raise ValueError(f"variable {self.name!r}: a unit string is required")
        if not isinstance(self.description, str) or not self.description.strip():
            raise ValueError(f"variable {self.name!r}: a description is required")
        needs_start = (self.causality in ("parameter", "input")
                       or self.initial in ("exact", "approx"))
        if needs_start and self.start is None:
            raise ValueError(f"variable {self.name!r}: a start value is required")
        if not needs_start and self.start is not None:
            raise ValueError(f"variable {self.name!r}: a start value is not allowed "
                             "(initial=calculated)")
        if self.start is not None and not math.isfinite(float(self.start)):
            raise ValueError(f"variable {self.name!r}: start value must be finite")
        if (self.array is None) != (self.index is None):
            raise ValueError(f"variable {self.name!r}: give both array and index, or neither")
        if self.array is not None and not all(part.isidentifier()
                                              for part in self.array.split(".")):
            raise ValueError(f"variable {self.name!r}: array must be an attribute path, "
                             f"got {self.array!r}")
        if self.array is not None and not (isinstance(self.index, int) and self.index >= 0):
            raise ValueError(f"variable {self.name!r}: index must be a non-negative int")
        if self.depends_on is not None and self.causality != "output":
            raise ValueError(f"variable {self.name!r}: depends_on is for outputs only")


def declare(signals: Iterable[Any], causality: str, *, start: Any = None,
            array: str | None = None, **kwargs: Any) -> tuple[Var, ...]:
    """One :class:`Var` per declared signal (anything with ``name``, ``unit``, ``description``).

    Parameters
    ----------
    signals : iterable
        The signals, e.g. ``reduced_order.signals.MEMS_GYRO_INPUTS``.
    causality : str
        Their FMI causality.
    start : float or mapping, optional
        One start value for all, or a mapping from name to start value.
    array : str, optional
        The signals are ``array[0]``, ``array[1]``, ... in order; or give ``index`` as a mapping
        from name to index in ``kwargs``.
    **kwargs
        Further :class:`Var` fields (``depends_on``, ``variability``, ``index`` as a mapping).
    """
    index = kwargs.pop("index", None)
    out = []
    for i, s in enumerate(signals):
        value = start.get(s.name) if isinstance(start, Mapping) else start
        idx = None if array is None else (index[s.name] if index is not None else i)
        out.append(Var(s.name, causality, s.unit, s.description,
                       start=None if value is None else float(value), array=array, index=idx,
                       **kwargs))
    return tuple(out)


def _encode(value: Any) -> Any:
    """Turn a state attribute into JSON-native data (ndarrays tagged with dtype/shape)."""
    if isinstance(value, np.ndarray):
        if np.iscomplexobj(value):
            return {"__ndarray__": value.real.tolist(), "imag": value.imag.tolist(),
                    "dtype": value.dtype.str, "shape": list(value.shape)}
        return {"__ndarray__": value.tolist(), "dtype": value.dtype.str, "shape": list(value.shape)}
    if isinstance(value, np.generic):
        return _encode(value.item())
    if isinstance(value, complex):
        return {"__complex__": [value.real, value.imag]}
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (list, tuple)):
        return [_encode(v) for v in value]
    if isinstance(value, dict) and all(isinstance(k, str) for k in value):
        return {k: _encode(v) for k, v in value.items()}
    raise TypeError(f"cannot store a {type(value).__name__} in the FMU state")


def _decode(value: Any) -> Any:
    """Inverse of :func:`_encode`."""
    if isinstance(value, dict):
        if "__ndarray__" in value:
            arr = np.array(value["__ndarray__"], dtype=float if "imag" in value else value["dtype"])
            if "imag" in value:
                arr = arr + 1j * np.array(value["imag"], dtype=float)
            return arr.astype(value["dtype"], copy=False).reshape(value["shape"])
        if "__complex__" in value:
            return complex(*value["__complex__"])
        return {k: _decode(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_decode(v) for v in value]
    return value


def _dedupe_sys_path(entry: str | None) -> None:
    """Drop repeated ``entry`` from sys.path (the wrapper prepends resources/ per instance)."""
    if entry and sys.path.count(entry) > 1:
        first = sys.path.index(entry)
        sys.path[first + 1:] = [p for p in sys.path[first + 1:] if p != entry]


class GyroSlaveBase(Fmi2Slave):
    """pythonfmu slave with declared variables, full FMU state and guarded FMI calls.

    Subclasses set the class attributes and override the hooks:

    ``variables``
        tuple of :class:`Var`, in value-reference order.
    ``state_attributes``
        extra attribute paths (``"_steps"``, ``"_drive.state"``; numpy arrays or JSON-able
        values) that belong to the FMU state, besides the arrays named by the variables.
        Everything that changes during a step must be reachable from these, or a restored
        state will not repeat the trajectory.
    ``default_experiment``
        a :class:`pythonfmu.DefaultExperiment` (start, stop, step size, tolerance).
    :meth:`allocate`
        create the state/input arrays (called by ``__init__``; keep it cheap).
    :meth:`validate_parameters`
        raise :class:`ParameterError` (or ``ValueError``) naming a bad parameter.
    :meth:`compute_initial`
        compute calculated parameters, caches and initial outputs.
    :meth:`advance`
        advance the state over one communication step; return ``False`` to reject the step,
        leaving the state untouched (compute into temporaries, then commit).
    :meth:`on_state_restored`
        rebuild caches after an FMU state was set.

    Parameters
    ----------
    **kwargs
        Passed by the pythonfmu wrapper (``instance_name``, ``resources``, ...).
    """

    author = "mems-gyro-fmu"
    variables: ClassVar[tuple[Var, ...]] = ()
    state_attributes: ClassVar[tuple[str, ...]] = ()
    default_experiment: ClassVar[DefaultExperiment | None] = None

    _var_by_name: ClassVar[dict[str, Var]] = {}
    _state_attrs: ClassVar[tuple[str, ...]] = ()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        names: dict[str, Var] = {}
        reserved = set(dir(GyroSlaveBase)) | {
            "vars", "instance_name", "resources", "visible", "log_queue", "guid", "author",
            "license", "version", "copyright", "modelName", "description", "default_experiment",
        }
        for var in cls.variables:
            if not isinstance(var, Var):
                raise TypeError(f"{cls.__name__}.variables must hold Var items, got {var!r}")
            var.check()
            if var.name in names:
                raise ValueError(f"{cls.__name__}: duplicate variable name {var.name!r}")
            if var.array is None and var.name in reserved:
                raise ValueError(f"{cls.__name__}: variable name {var.name!r} "
                                 "clashes with an attribute")
            names[var.name] = var
        for var in cls.variables:
            for dep in var.depends_on or ():
                if dep not in names or names[dep].causality != "input":
                    raise ValueError(f"{cls.__name__}: {var.name} depends_on {dep!r}, "
                                     "which is not an input")
        arrays = tuple(dict.fromkeys(v.array for v in cls.variables if v.array is not None))
        cls._var_by_name = names
        cls._state_attrs = tuple(dict.fromkeys(arrays + tuple(cls.state_attributes)))

    # ------------------------------------------------------------------ construction
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        _dedupe_sys_path(self.resources)
        self._initialized = False
        self._failed: str | None = None
        self._time = 0.0
        self._stop_time: float | None = None
        self._tolerance: float | None = None
        self._bad_inputs: set[str] = set()
        self.allocate()
        getters: list[Callable[[], float]] = []
        setters: list[Callable[[float], None]] = []
        for var in self.variables:
            getter, store, setter = self._accessors(var)
            getters.append(getter)
            setters.append(setter)
            if var.start is not None:
                store(float(var.start))
            elif var.array is None and not hasattr(self, var.name):
                setattr(self, var.name, 0.0)
            kw: dict[str, Any] = dict(
                causality=getattr(Fmi2Causality, var.causality),
                variability=getattr(Fmi2Variability, var.fmi_variability),
                description=var.description,
                getter=getter,
                setter=setter,
            )
            if var.initial is not None:
                kw["initial"] = getattr(Fmi2Initial, var.initial)
            self.register_variable(Real(var.name, **kw))
        self._getters = getters
        self._setters = setters

    def _accessors(self, var: Var) -> tuple[Callable[[], float], Callable[[float], None],
                                            Callable[[float], None]]:
        """Getter, raw store and FMI setter (with the causality rules) of one variable."""
        name, arr, idx = var.name, var.array, var.index
        if arr is None:
            def get() -> float:
                return float(getattr(self, name))

            def store(v: float) -> None:
                setattr(self, name, v)
        else:
            target = operator.attrgetter(arr)

            def get() -> float:
                return float(target(self)[idx])

            def store(v: float) -> None:
                target(self)[idx] = v

        if var.causality == "input":
            bad = self._bad_inputs

            def set_input(v: float) -> None:
                if v - v == 0.0:  # finite
                    bad.discard(name)
                else:
                    bad.add(name)
                store(v)
            return get, store, set_input
        if var.causality in ("output", "calculatedParameter"):
            def reject(v: float) -> None:
                self._log_error(f"cannot set {var.causality} '{name}'; value ignored")
            return get, store, reject
        if var.causality == "parameter" and var.fmi_variability == "fixed":
            def set_fixed(v: float) -> None:
                if self._initialized:
                    self._log_error(f"cannot set fixed parameter '{name}' after "
                                    "initialisation; value ignored")
                else:
                    store(v)
            return get, store, set_fixed
        return get, store, store

    # ------------------------------------------------------------------ hooks
    def allocate(self) -> None:
        """Create the arrays named in ``variables``/``state_attributes`` (override)."""

    def validate_parameters(self) -> None:
        """Check the parameters; raise :class:`ParameterError` naming the bad one (override)."""

    def compute_initial(self) -> None:
        """Compute calculated parameters, caches and initial outputs (override)."""

    def advance(self, current_time: float, step_size: float) -> bool:
        """Advance the state by one communication step (override).

        Parameters
        ----------
        current_time : float
            Communication point at the start of the step [s].
        step_size : float
            Communication step size, > 0 [s].

        Returns
        -------
        bool
            ``False`` rejects the step; the state must then be unchanged.
        """
        raise NotImplementedError

    def on_state_restored(self) -> None:
        """Rebuild caches after :meth:`_set_fmu_state` (override if needed)."""

    # ------------------------------------------------------------------ error handling
    def _fatal(self, message: str) -> None:
        """Log ``message`` as an error and raise, so pythonfmu returns ``fmi2Fatal``.

        The wrapper drops one reference to the instance, its class and its log queue when a
        call raises; one extra reference to each is pinned here so that later calls and
        ``fmi2FreeInstance`` do not touch freed objects (the objects are leaked instead).
        """
        self._log_error(message)
        _PINNED.extend((self, type(self), self.log_queue))
        raise RuntimeError(message)

    def _log_error(self, message: str) -> None:
        # the FMI logger treats the message as a printf format: escape '%'
        self.log(message.replace("%", "%%"), Fmi2Status.error)

    # ------------------------------------------------------------------ FMI entry points
    def setup_experiment(self, start_time: float = 0.0, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        self._time = float(start_time)
        self._stop_time = stop_time
        self._tolerance = tolerance

    def enter_initialization_mode(self) -> None:
        pass

    def exit_initialization_mode(self) -> None:
        self._failed = None
        try:
            for var, get in zip(self.variables, self._getters):
                if var.causality == "parameter":
                    value = get()
                    if not math.isfinite(value):
                        raise ParameterError(var.name, "must be finite", value)
            self.validate_parameters()
            self.compute_initial()
        except ValueError as exc:
            self._failed = f"initialisation failed: {exc}"
        except Exception as exc:  # a bug: report it the same way, never crash the importer
            self._failed = (f"initialisation failed with {type(exc).__name__}: {exc}\n"
                            + traceback.format_exc(limit=5))
        if self._failed is not None:
            self._fatal(self._failed)
        self._initialized = True

    def do_step(self, current_time: float, step_size: float) -> bool:
        if not self._initialized:
            self._log_error(self._failed or "doStep called before a successful initialisation")
            return False
        if self._bad_inputs:
            names = ", ".join(sorted(self._bad_inputs))
            self._log_error(f"non-finite input(s) {names} at t={current_time!r}; "
                            "step rejected, state unchanged")
            return False
        if not (step_size > 0.0 and step_size - step_size == 0.0):
            self._log_error(f"invalid communication step size {step_size!r}; step rejected")
            return False
        try:
            ok = self.advance(current_time, step_size)
        except Exception as exc:
            self._log_error(f"step at t={current_time!r} failed with {type(exc).__name__}: {exc}")
            return False
        if not ok:
            self._log_error(f"step at t={current_time!r} rejected by the model "
                            f"(advance returned {ok!r})")
            return False
        self._time = current_time + step_size
        return True

    def terminate(self) -> None:
        pass

    def get_real(self, vrs: list[int]) -> list[float]:
        try:
            getters = self._getters
            return [getters[vr]() for vr in vrs]
        except Exception as exc:
            self._fatal(f"fmi2GetReal({vrs!r}) failed: {type(exc).__name__}: {exc}")

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        try:
            setters = self._setters
            for vr, value in zip(vrs, values):
                setters[vr](value)
        except Exception as exc:
            self._fatal(f"fmi2SetReal({vrs!r}) failed: {type(exc).__name__}: {exc}")

    def get_integer(self, vrs: list[int]) -> list[int]:
        if vrs:
            self._fatal(f"fmi2GetInteger({vrs!r}): this FMU has no Integer variables")
        return []

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        if vrs:
            self._fatal(f"fmi2GetBoolean({vrs!r}): this FMU has no Boolean variables")
        return []

    def get_string(self, vrs: list[int]) -> list[str]:
        if vrs:
            self._fatal(f"fmi2GetString({vrs!r}): this FMU has no String variables")
        return []

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        if vrs:
            self._fatal(f"fmi2SetInteger({vrs!r}): this FMU has no Integer variables")

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        if vrs:
            self._fatal(f"fmi2SetBoolean({vrs!r}): this FMU has no Boolean variables")

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        if vrs:
            self._fatal(f"fmi2SetString({vrs!r}): this FMU has no String variables")

    # ------------------------------------------------------------------ FMU state
    def _get_fmu_state(self) -> dict[str, Any]:
        try:
            plain = {v.name: getattr(self, v.name) for v in self.variables if v.array is None}
            attrs = {name: _encode(operator.attrgetter(name)(self)) for name in self._state_attrs}
            return {
                "format": _STATE_FORMAT,
                "model": type(self).__name__,
                "vars": {k: float(x) for k, x in plain.items()},
                "attrs": attrs,
                "base": {"initialized": self._initialized, "failed": self._failed,
                         "time": self._time},
            }
        except Exception as exc:
            self._fatal(f"fmi2GetFMUstate failed: {type(exc).__name__}: {exc}")

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        try:
            if not isinstance(state, dict) or state.get("format") != _STATE_FORMAT:
                raise ValueError("not an FMU state of this FMU (unknown format)")
            if state.get("model") != type(self).__name__:
                raise ValueError(f"FMU state belongs to model {state.get('model')!r}")
            for name, value in state["vars"].items():
                if name not in self._var_by_name or self._var_by_name[name].array is not None:
                    raise ValueError(f"unknown variable {name!r} in FMU state")
                setattr(self, name, float(value))
            for name, value in state["attrs"].items():
                if name not in self._state_attrs:
                    raise ValueError(f"unknown attribute {name!r} in FMU state")
                new = _decode(value)
                owner_path, _, attr = name.rpartition(".")
                owner = operator.attrgetter(owner_path)(self) if owner_path else self
                cur = getattr(owner, attr, None)
                if (isinstance(new, np.ndarray) and isinstance(cur, np.ndarray)
                        and cur.shape == new.shape and cur.dtype == new.dtype):
                    cur[...] = new  # in place: views of the array stay valid
                else:
                    setattr(owner, attr, new)
            base = state["base"]
            self._initialized = bool(base["initialized"])
            self._failed = base["failed"]
            self._time = float(base["time"])
            self._bad_inputs.clear()
            for i, var in enumerate(self.variables):
                if var.causality == "input":
                    v = self._getters[i]()
                    if not v - v == 0.0:
                        self._bad_inputs.add(var.name)
            self.on_state_restored()
        except Exception as exc:
            self._fatal(f"fmi2SetFMUstate failed: {type(exc).__name__}: {exc}")

    @staticmethod
    def _fmu_state_to_bytes(state: dict[str, Any]) -> bytes:
        return json.dumps(state).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict[str, Any]:
        # never raise here: the wrapper has no instance to keep alive for a static call
        try:
            return json.loads(state.decode("utf-8"))
        except Exception as exc:
            return {"format": None, "error": f"cannot deserialise FMU state: {exc}"}

    # ------------------------------------------------------------------ builder metadata
    @classmethod
    def fmu_metadata(cls) -> dict[str, dict[str, Any]]:
        """Per-variable metadata for the builder: unit, description, depends_on, start.

        Returns
        -------
        dict
            ``{name: {"unit", "description", "causality", "depends_on", "start"}}`` in
            value-reference order.
        """
        return {
            v.name: {"unit": v.unit, "description": v.description, "causality": v.causality,
                     "depends_on": v.depends_on, "start": v.start}
            for v in cls.variables
        }


class AlgorithmSlave:
    """A slave around a discrete-time algorithm object (the drive and sense electronics).

    A mixin before :class:`GyroSlaveBase`. Subclasses set ``algorithm_class``: a class with
    ``INTERFACE`` (a ``reduced_order.signals.Interface``: description, parameters, inputs and
    outputs in the algorithm's order), ``INTEGER_PARAMETERS`` (names; the algorithm checks their
    range) and ``from_parameters(dict)`` returning an object with ``state`` and ``outputs``
    arrays and ``step(h, *inputs)``. The build ships ``<ClassName>_defaults.json`` beside the
    slave module: the parameter start values, ``"_experiment"`` (the default experiment's
    keyword arguments) and ``"_version"``. The description, the variables, the default
    experiment and the version are derived from these. The algorithm's state and outputs are the
    FMU state; a step that produces non-finite values is rejected and rolled back.
    """

    algorithm_class: ClassVar[Any] = None
    defaults: ClassVar[Mapping[str, Any]] = {}
    state_attributes = ("_x",)

    def __init_subclass__(cls, **kwargs: Any) -> None:
        if cls.algorithm_class is not None:
            module_file = Path(sys.modules[cls.__module__].__file__)
            cls.defaults = json.loads(
                module_file.with_name(f"{cls.__name__}_defaults.json").read_text())
            interface = cls.algorithm_class.INTERFACE
            cls.description = interface.description
            cls.version = cls.defaults["_version"]
            cls.variables = (declare(interface.parameters, "parameter", start=cls.defaults)
                             + declare(interface.inputs, "input", start=0.0, array="_u")
                             + declare(interface.outputs, "output", array="_y", depends_on=()))
            cls.default_experiment = DefaultExperiment(**cls.defaults["_experiment"])
        super().__init_subclass__(**kwargs)

    def allocate(self) -> None:
        interface = self.algorithm_class.INTERFACE
        self._u = np.zeros(len(interface.inputs))
        self._y = np.zeros(len(interface.outputs))
        self._x = np.zeros(0)
        self._algorithm = None

    def _make(self) -> Any:
        p = {name: float(getattr(self, name)) for name in self.algorithm_class.PARAMETERS}
        for name in self.algorithm_class.INTEGER_PARAMETERS:
            if not p[name].is_integer():
                raise ParameterError(name, "must be an integer", p[name])
            p[name] = int(p[name])
        return self.make_algorithm(p)  # ValueError names the parameter

    def make_algorithm(self, parameters: dict[str, Any]) -> Any:
        """The algorithm for ``parameters``: ``algorithm_class.from_parameters(parameters)``.

        Each slave defines this method itself (a one-line call). pythonfmu 0.7.0 re-executes the
        slave module for every instance and releases the previous module object: a slave class
        with no function of its own in the slave module crashes the second ``fmi2Instantiate``
        after a ``fmi2FreeInstance`` (a function defined there keeps the module's namespace
        alive; holding the namespace explicitly from the class corrupts the heap at interpreter
        exit instead).

        Parameters
        ----------
        parameters : dict of str to float
            Validated parameter values (integers converted).
        """
        return self.algorithm_class.from_parameters(parameters)

    def validate_parameters(self) -> None:
        self._make()

    def _link(self) -> None:
        self._x = self._algorithm.state
        self._y = self._algorithm.outputs

    def compute_initial(self) -> None:
        self._algorithm = self._make()
        self._link()

    def on_state_restored(self) -> None:
        if not self._initialized:
            return
        x, y = np.array(self._x, dtype=float), np.array(self._y, dtype=float)
        if self._algorithm is None:
            self._algorithm = self._make()
        if x.shape != self._algorithm.state.shape:
            raise ValueError(f"FMU state has {x.size} internal states, "
                             f"expected {self._algorithm.state.size}")
        self._algorithm.state[...] = x
        self._algorithm.outputs[...] = y
        self._link()

    def advance(self, current_time: float, step_size: float) -> bool:
        x_save, y_save = self._x.copy(), self._y.copy()
        try:
            self._algorithm.step(step_size, *self._u)
            ok = math.isfinite(float(self._y.sum()) + float(self._x.sum()))
        except Exception:
            self._x[...], self._y[...] = x_save, y_save
            raise
        if not ok:
            self._x[...], self._y[...] = x_save, y_save
            self._log_error(f"step at t={current_time!r} gave non-finite values; step rejected")
            return False
        return True
