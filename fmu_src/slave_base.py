"""The Python side of the project's FMI 2.0 runtime: the base class of every FMU slave.

A slave declares each FMI variable once, as a :class:`Var` in the class attribute ``variables``,
and overrides a few hooks (:meth:`GyroSlaveBase.allocate`, ``validate_parameters``,
``compute_initial``, ``advance``). The project's FMI binary (``fmu_src/runtime/*.c``)
drives it:

* **Values in tables.** Each instance owns three arrays indexed by value reference: Real
  (float64), Integer and Boolean (int32). ``fmi2Get*``/``fmi2Set*`` copy to and from them in C,
  checking per-variable access flags (:attr:`GyroSlaveBase._fmi_access`); no Python call per
  value. A variable declared with ``array="_buf"`` lives in the table too: ``self._buf`` is a
  view of its slots, so the model steps the FMU's variables in place. Other variables are
  properties that read and write their slot.
* **Calls.** The binary calls the ``_fmi_*`` methods below for the mode changes and the FMU
  state, and :meth:`GyroSlaveBase.advance` for ``fmi2DoStep``; an exception becomes
  ``fmi2Error`` with its message in the instance's log (:class:`ParameterError` names the
  parameter). Messages queue in ``_fmi_log`` and the binary hands them to the instance's own FMI
  logger.
* **Input derivatives.** The Real inputs named in ``input_derivatives`` accept their first
  time derivative (``fmi2SetRealInputDerivatives``, order 1): the binary writes it into
  ``_fmi_input_derivatives`` (indexed like the Real table) for the next step only, and clears
  it after an accepted step (:meth:`GyroSlaveBase.derivative_view`).
* **Ranges.** Every value has a documented range, the modelDescription's ``min`` and ``max``
  (:attr:`Var.minimum`, :attr:`Var.maximum`); a Real without one of its own is bounded by
  :data:`VALUE_LIMIT`. A parameter outside its range fails initialisation naming it and the
  range; an input outside it (or NaN) rejects the next step with ``fmi2Discard``; a slave may
  narrow the ranges of its outputs when it builds its model (``_fmi_real_bounds``).
* **Steps.** The binary keeps a copy of the Real table over each step: a step that returns
  ``False``, raises, or leaves a value of the table outside its range gives ``fmi2Discard``
  (an exception: ``fmi2Error``) with every table entry as before the step, and
  :meth:`GyroSlaveBase.discard_step` undoes the rest.
* **FMU state.** :meth:`GyroSlaveBase._fmi_get_state` writes the tables, the declared
  ``state_attributes`` and :meth:`GyroSlaveBase.extra_state` into one byte string (a JSON header
  and the raw arrays: a restore is bit-exact) closed by the SHA-256 of all of it.
  :meth:`GyroSlaveBase._fmi_set_state` validates it completely (checksum, format, model,
  dtypes, shapes, every value within its range, parameters) before it changes anything, builds
  the model when the instance was only instantiated, and restores the previous state if
  anything fails.

Standard library and numpy only: vendored into each FMU under a package name unique to that FMU
(:func:`fmu_src.fmu_builder.vendor_package`).
"""

from __future__ import annotations

import hashlib
import importlib
import json
import math
import operator
import struct
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from pythonfmu.fmi2slave import Fmi2Slave
from pythonfmu.logmsg import LogMsg

from reduced_order.signals import interval_text

__all__ = [
    "Var",
    "declare",
    "DefaultExperiment",
    "AlgorithmSlave",
    "GyroSlaveBase",
    "ParameterError",
    "check_positive",
    "check_range",
    "FMI_STATUS",
    "PYTHONFMU_DESCRIPTION_FILE",
    "build_defaults",
]

#: FMI 2.0 status codes of the log queue
FMI_STATUS = {"ok": 0, "warning": 1, "discard": 2, "error": 3, "fatal": 4}
_CAUSALITIES = ("parameter", "calculatedParameter", "input", "output", "local")
_TYPES = ("Real", "Integer", "Boolean")
_DEFAULT_VARIABILITY = {
    "parameter": "fixed",
    "calculatedParameter": "fixed",
    "input": "continuous",
    "output": "continuous",
    "local": "continuous",
}
# access flags of fmu_src/runtime/fmi2_bridge.c
_EXISTS, _SET_BEFORE_STEP, _SET_STEPPING, _INPUT, _DERIVATIVE = 8, 1, 2, 4, 16
_STATE_MAGIC = b"GYROFMU-STATE\x00\x01\x00"
_STATE_FORMAT = 3
_CHECKSUM_SIZE = 32  # SHA-256 of everything before it
#: the largest magnitude of any Real value of an FMU without a range of its own (SI units):
#: far beyond every physical value of the models, small enough that no step can overflow
VALUE_LIMIT = 1e30
_DERIVATIVES = "input_derivatives"  # the FMU state's array of the input derivatives
_TABLE_DTYPES = (np.dtype("<f8"), np.dtype("<i4"), np.dtype("<i4"))
_TABLE_NAMES = ("real", "integer", "boolean")
_MODES = ("Instantiated", "Initialization", "Step", "Terminated")
#: the modelDescription the build hands pythonfmu's builder, in the staged resources
PYTHONFMU_DESCRIPTION_FILE = "pythonfmu_model_description.xml"
#: the slave modules' namespaces, one entry per run of a module's code under pythonfmu's binary:
#: pythonfmu 0.7.0 releases a reference to the namespace each time it instantiates the slave
#: (it runs the module's code again in it), and each run adds one back here (appended by the
#: build to the slave script it packs with pythonfmu)
PYTHONFMU_HELD_NAMESPACES: list[dict[str, Any]] = []
#: class attributes of a slave that pythonfmu's Fmi2Slave.__init__ sets to None per instance
_CLASS_DECLARATIONS = ("author", "description", "version", "default_experiment")



def build_defaults(module_file: str, file_name: str) -> dict[str, Any]:
    """The start values the build ships beside a slave module, ``resources/<file_name>``; in
    the source tree, where there is no such file, those the build would write
    (``fmu_src.build.slave_defaults``).

    Parameters
    ----------
    module_file : str
        The slave module's ``__file__``.
    file_name : str
        The defaults file's name.
    """
    path = Path(module_file).with_name(file_name)
    if path.is_file():
        return json.loads(path.read_text(encoding="utf-8"))
    # only in the source tree (an FMU always has the file): the build's own computation
    return importlib.import_module("fmu_src.build").slave_defaults(file_name)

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
class DefaultExperiment:
    """The FMU's DefaultExperiment (modelDescription.xml).

    Parameters
    ----------
    start_time, stop_time : float
        Start and stop time [s]; ``stop_time / step_size`` should be an integer.
    step_size : float
        Communication step [s].
    tolerance : float
        Relative tolerance (informative: the FMUs step exactly).
    """

    start_time: float
    stop_time: float
    step_size: float
    tolerance: float = 1e-8


@dataclass(frozen=True)
class Var:
    """Declaration of one FMI 2.0 variable.

    Parameters
    ----------
    name : str
        FMI name; a Python identifier not starting with ``_``.
    causality : str
        ``"parameter"``, ``"calculatedParameter"``, ``"input"``, ``"output"`` or ``"local"``.
    unit : str
        SI unit string (``"rad"``, ``"rad/s"``, ``"N.m"``, ``"m/s2"``, ``"1"``, ...); written for
        Real variables only.
    description : str
        One-line description written into modelDescription.xml.
    start : float, optional
        Start value; required for parameters and inputs, not allowed for calculated values.
    variability : str, optional
        FMI variability; default ``fixed`` for (calculated) parameters, else ``continuous``
        (``discrete`` for Integer and Boolean inputs and outputs).
    array : str, optional
        Real variables only: name of the array attribute that holds the value (``"_buf"``);
        the value is ``array[index]``. The array is a view of the instance's Real table, so its
        slots must be ``0 .. n-1`` without gaps. Without it the value is the attribute ``name``.
    index : int, optional
        Index into ``array``.
    depends_on : tuple of str, optional
        Outputs only: the inputs the output depends on directly within a step (written to
        ``ModelStructure/Outputs``). ``()`` means no direct feedthrough; ``None`` (default)
        omits the attribute, which FMI reads as "depends on all inputs".
    initial : str, optional
        FMI ``initial`` attribute when it differs from the default of the causality.
    type : str
        ``"Real"`` (default), ``"Integer"`` or ``"Boolean"``.
    minimum, maximum : float, optional
        Real and Integer variables: the documented range, both ends included (the
        modelDescription's ``min`` and ``max``). A parameter outside it fails initialisation, an
        input outside it rejects the step (``fmi2Discard``).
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
    type: str = "Real"
    minimum: float | None = None
    maximum: float | None = None

    @property
    def fmi_variability(self) -> str:
        """The effective FMI variability."""
        if self.variability:
            return self.variability
        if self.type != "Real" and self.causality in ("input", "output", "local"):
            return "discrete"
        return _DEFAULT_VARIABILITY[self.causality]

    def check(self) -> None:
        """Raise ``TypeError``/``ValueError`` if the declaration is inconsistent."""
        if not (isinstance(self.name, str) and self.name.isidentifier()
                and not self.name.startswith("_")):
            raise ValueError(f"variable name {self.name!r} must be an identifier "
                             "not starting with '_'")
        if self.causality not in _CAUSALITIES:
            raise ValueError(f"variable {self.name!r}: unknown causality {self.causality!r}")
        if self.type not in _TYPES:
            raise ValueError(f"variable {self.name!r}: unknown type {self.type!r}")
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
        if self.type == "Integer" and self.start is not None and not float(
                self.start).is_integer():
            raise ValueError(f"variable {self.name!r}: Integer start value must be an integer")
        if self.type == "Boolean" and self.start is not None and float(self.start) not in (0, 1):
            raise ValueError(f"variable {self.name!r}: Boolean start value must be 0 or 1")
        if (self.array is None) != (self.index is None):
            raise ValueError(f"variable {self.name!r}: give both array and index, or neither")
        if self.array is not None and (self.type != "Real" or not self.array.isidentifier()):
            raise ValueError(f"variable {self.name!r}: array must be an attribute name of a "
                             f"Real array, got {self.array!r}")
        if self.array is not None and not (isinstance(self.index, int) and self.index >= 0):
            raise ValueError(f"variable {self.name!r}: index must be a non-negative int")
        if self.depends_on is not None and self.causality != "output":
            raise ValueError(f"variable {self.name!r}: depends_on is for outputs only")
        if (self.minimum, self.maximum) != (None, None):
            low, high = self.bounds
            if self.type == "Boolean" or not low <= high:
                raise ValueError(f"variable {self.name!r}: invalid range [{low}, {high}]")
            if self.start is not None and not low <= self.start <= high:
                raise ValueError(f"variable {self.name!r}: start value {self.start!r} lies "
                                 f"outside its range {self.range_text()}")

    @property
    def bounds(self) -> tuple[float, float]:
        """``(minimum, maximum)``, unbounded ends as -inf and inf."""
        return (-math.inf if self.minimum is None else float(self.minimum),
                math.inf if self.maximum is None else float(self.maximum))

    def range_text(self) -> str:
        """The documented range as text, e.g. ``"[0, 8]"`` or ``"[1e-06, 0.01] m"``."""
        return interval_text(*self.bounds, self.unit)

    def access(self) -> int:
        """The access flags of the FMI binary: when may a host set this variable."""
        flags = _EXISTS
        if self.causality == "input":
            flags |= _SET_BEFORE_STEP | _SET_STEPPING | (_INPUT if self.type == "Real" else 0)
        elif self.causality == "parameter":
            flags |= _SET_BEFORE_STEP
            if self.fmi_variability == "tunable":
                flags |= _SET_STEPPING
        elif self.initial in ("exact", "approx"):
            flags |= _SET_BEFORE_STEP
        return flags


def declare(signals: Iterable[Any], causality: str, *, start: Any = None,
            array: str | None = None, **kwargs: Any) -> tuple[Var, ...]:
    """One :class:`Var` per declared signal (anything with ``name``, ``unit``, ``description``
    and optionally ``type``).

    Parameters
    ----------
    signals : iterable
        The signals, e.g. ``reduced_order.signals.MEMS_GYRO_INPUTS``.
    causality : str
        Their FMI causality.
    start : float or mapping, optional
        One start value for all, or a mapping from name to start value; a signal it does not
        name starts at its ``default`` (if it has one).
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
        if value is None:
            value = getattr(s, "default", None)
        idx = None if array is None else (index[s.name] if index is not None else i)
        out.append(Var(s.name, causality, s.unit, s.description,
                       start=None if value is None else float(value), array=array, index=idx,
                       type=getattr(s, "type", "Real"), minimum=getattr(s, "minimum", None),
                       maximum=getattr(s, "maximum", None), **kwargs))
    return tuple(out)


def _slot_property(kind: int, slot: int, convert: Any) -> property:
    def get(self: GyroSlaveBase) -> Any:
        return convert(self._fmi_tables[kind][slot])

    def put(self: GyroSlaveBase, value: Any) -> None:
        self._fmi_tables[kind][slot] = value

    return property(get, put)


class GyroSlaveBase(Fmi2Slave):
    """An FMU slave with declared variables, value tables, a full FMU state and guarded steps.

    A :class:`pythonfmu.Fmi2Slave`: the project's FMI binary calls the ``_fmi_*`` methods and
    works on the value tables directly; pythonfmu's binary calls the Fmi2Slave methods
    (``get_real``, ``do_step``, ...), which run the same model on the same tables.

    Subclasses set the class attributes and override the hooks:

    ``variables``
        tuple of :class:`Var`; the modelDescription lists them in this order.
    ``state_attributes``
        names of further numpy arrays (attributes of the instance) that belong to the FMU
        state besides the tables. Everything that changes during a step must be in the tables,
        in these arrays or in :meth:`extra_state`, or a restored state will not repeat the
        trajectory.
    ``default_experiment``
        a :class:`DefaultExperiment`.
    ``input_derivatives``
        names of the Real inputs whose first time derivative the model uses
        (``canInterpolateInputs``); empty: none.
    :meth:`allocate`
        create the model's working objects (called by ``__init__`` and ``fmi2Reset``; cheap).
    :meth:`validate_parameters`
        raise :class:`ParameterError` (or ``ValueError``) naming a bad parameter.
    :meth:`compute_initial`
        build the model, compute calculated parameters and initial outputs.
    :meth:`advance`
        advance the state over one communication step; return ``False`` to reject the step
        (the tables are then restored; :meth:`discard_step` restores the rest).

    Parameters
    ----------
    instance_name : str
        The FMI instance name.
    resources : str
        The FMU's ``resources/`` directory.
    """

    author: ClassVar[str] = "mems-gyro-fmu"
    description: ClassVar[str] = ""
    version: ClassVar[str] = ""
    variables: ClassVar[tuple[Var, ...]] = ()
    state_attributes: ClassVar[tuple[str, ...]] = ()
    default_experiment: ClassVar[DefaultExperiment | None] = None
    input_derivatives: ClassVar[tuple[str, ...]] = ()

    #: set by the FMU's bootstrap (resources/gyrofmu_slave.json)
    _fmi_guid: ClassVar[str] = ""
    _fmi_layout: ClassVar[dict[str, tuple[int, int]]] = {}
    _fmi_arrays: ClassVar[dict[str, tuple[int, int]]] = {}
    _fmi_access: ClassVar[tuple[bytes, bytes, bytes]] = (b"", b"", b"")
    _fmi_names: ClassVar[tuple[tuple[str, ...], ...]] = ((), (), ())
    _fmi_start: ClassVar[tuple[np.ndarray, ...]] = ()
    _fmi_parameter_slots: ClassVar[tuple[np.ndarray, ...]] = ()
    _fmi_real_inputs: ClassVar[np.ndarray] = np.zeros(0, dtype=int)
    _fmi_bounds: ClassVar[tuple[np.ndarray, ...]] = ()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if not cls.variables:
            return
        names: dict[str, Var] = {}
        for var in cls.variables:
            if not isinstance(var, Var):
                raise TypeError(f"{cls.__name__}.variables must hold Var items, got {var!r}")
            var.check()
            if var.name in names:
                raise ValueError(f"{cls.__name__}: duplicate variable name {var.name!r}")
            if var.array is None and hasattr(GyroSlaveBase, var.name):
                raise ValueError(f"{cls.__name__}: variable name {var.name!r} clashes with an "
                                 "attribute")
            names[var.name] = var
        for var in cls.variables:
            for dep in var.depends_on or ():
                if dep not in names or names[dep].causality != "input":
                    raise ValueError(f"{cls.__name__}: {var.name} depends_on {dep!r}, "
                                     "which is not an input")
        # Real table: the arrays first (each a run of slots), then the other Real variables
        layout: dict[str, tuple[int, int]] = {}
        arrays: dict[str, tuple[int, int]] = {}
        for name in dict.fromkeys(v.array for v in cls.variables if v.array is not None):
            members = [v for v in cls.variables if v.array == name]
            if sorted(v.index for v in members) != list(range(len(members))):
                raise ValueError(f"{cls.__name__}: the variables in array {name!r} must fill "
                                 f"slots 0..{len(members) - 1} without gaps")
            offset = sum(size for _, size in arrays.values())
            arrays[name] = (offset, len(members))
            for v in members:
                layout[v.name] = (0, offset + v.index)
        counts = [sum(size for _, size in arrays.values()), 0, 0]
        for var in cls.variables:
            if var.array is None:
                kind = _TYPES.index(var.type)
                layout[var.name] = (kind, counts[kind])
                counts[kind] += 1
        by_slot: list[list[Var | None]] = [[None] * n for n in counts]
        for var in cls.variables:
            kind, slot = layout[var.name]
            by_slot[kind][slot] = var
        for name in cls.input_derivatives:
            if name not in names or names[name].causality != "input" or names[name].type != "Real":
                raise ValueError(f"{cls.__name__}: input_derivatives names {name!r}, which is "
                                 "not a Real input")
        cls._fmi_layout = layout
        cls._fmi_arrays = arrays
        cls._fmi_access = tuple(
            bytes(v.access() | (_DERIVATIVE if v.name in cls.input_derivatives else 0)
                  for v in row) for row in by_slot)
        cls._fmi_names = tuple(tuple(v.name for v in row) for row in by_slot)
        cls._fmi_start = tuple(
            np.array([0 if v.start is None else v.start for v in row], dtype=dt)
            for row, dt in zip(by_slot, _TABLE_DTYPES))
        cls._fmi_real_inputs = np.array(
            [i for i, v in enumerate(by_slot[0]) if v.causality == "input"], dtype=int)
        cls._fmi_parameter_slots = tuple(
            np.array([i for i, v in enumerate(row) if v.causality == "parameter"], dtype=int)
            for row in by_slot)
        # the range of every value, shape (2, n) per table: a Real without a range of its own
        # is bounded by VALUE_LIMIT, an Integer by its type, a Boolean is 0 or 1
        unbounded = ((-VALUE_LIMIT, VALUE_LIMIT), (-2.0 ** 31, 2.0 ** 31 - 1), (0.0, 1.0))
        cls._fmi_bounds = tuple(
            np.array([[v.bounds[0] if v.minimum is not None else unbounded[k][0],
                       v.bounds[1] if v.maximum is not None else unbounded[k][1]]
                      for v in row], dtype=float).reshape(-1, 2).T.copy()
            for k, row in enumerate(by_slot))
        convert = (float, int, bool)
        for var in cls.variables:
            if var.array is None:
                kind, slot = layout[var.name]
                setattr(cls, var.name, _slot_property(kind, slot, convert[kind]))

    @classmethod
    def value_reference(cls, name: str) -> int:
        """The FMI value reference of variable ``name``: its slot, counted over the Real,
        Integer and Boolean tables in turn (unique across types)."""
        kind, slot = cls._fmi_layout[name]
        return slot + sum(len(cls._fmi_names[k]) for k in range(kind))

    # ------------------------------------------------------------------ construction
    def __init__(self, instance_name: str = "instance", resources: str = ".", **kwargs: Any
                 ) -> None:
        super().__init__(instance_name=instance_name, resources=resources, **kwargs)
        for name in _CLASS_DECLARATIONS:  # the class declares them, not None per instance
            self.__dict__.pop(name, None)
        cls = type(self)
        self.resources = Path(resources)
        #: pythonfmu's binary passes its logger; the project's binary does not
        self._pythonfmu_host = "logger" in kwargs
        self._pythonfmu_mode, self._pythonfmu_time = 0, 0.0
        self._fmi_tables = tuple(start.copy() for start in cls._fmi_start)
        #: the range of each Real value, rows minimum and maximum: an input outside it rejects
        #: the step, a step that leaves any value outside it is discarded, a state outside it
        #: is refused (a slave may narrow it in compute_initial)
        self._fmi_real_bounds = cls._fmi_bounds[0].copy()
        self._fmi_input_derivatives = np.zeros_like(self._fmi_tables[0])
        self._fmi_log: list[tuple[int, str, str]] = []
        reals = self._fmi_tables[0]
        for name, (offset, size) in cls._fmi_arrays.items():
            setattr(self, name, reals[offset:offset + size])  # views: the model steps the table
        self._initialized = False
        self.allocate()

    # ------------------------------------------------------------------ hooks
    def allocate(self) -> None:
        """Create the model's working objects; the table views already exist (override)."""

    def validate_parameters(self) -> None:
        """Check the parameters; raise :class:`ParameterError` naming the bad one (override)."""

    def compute_initial(self) -> None:
        """Build the model, compute calculated parameters and initial outputs (override)."""

    def advance(self, current_time: float, step_size: float) -> bool:
        """Advance the state by one communication step (override).

        Parameters
        ----------
        current_time : float
            Communication point at the start of the step [s].
        step_size : float
            Communication step size, finite and > 0 [s].

        Returns
        -------
        bool
            ``False`` rejects the step (``fmi2Discard``).
        """
        raise NotImplementedError

    def discard_step(self) -> None:
        """Undo a rejected step outside the tables (override; the tables are restored)."""

    def extra_state(self) -> dict[str, Any]:
        """JSON-able values besides the arrays that belong to the FMU state (override)."""
        return {}

    def restore_extra_state(self, values: Mapping[str, Any]) -> None:
        """Validate and apply :meth:`extra_state` values; raise ``ValueError`` (override)."""
        if values:
            raise ValueError(f"unexpected extra state {sorted(values)}")

    def on_state_restored(self) -> None:
        """Re-link working objects to restored arrays; raise ``ValueError`` if they are
        inconsistent (override)."""

    def derivative_view(self, array: str, start: int, stop: int) -> np.ndarray:
        """The input derivatives of ``array[start:stop]`` (a view, zero unless the host set them
        for the coming step) [unit of the input per s].

        Parameters
        ----------
        array : str
            Name of a declared array (``"_u"``).
        start, stop : int
            Its slots.
        """
        offset = type(self)._fmi_arrays[array][0]
        return self._fmi_input_derivatives[offset + start:offset + stop]

    def log(self, message: str, status: str = "ok", category: str = "logAll") -> None:
        """Queue a message for the instance's FMI logger.

        Parameters
        ----------
        message : str
            The text (no printf formatting is applied).
        status : str
            ``"ok"``, ``"warning"``, ``"discard"``, ``"error"`` or ``"fatal"``; errors and
            warnings reach the logger also when debug logging is off.
        category : str
            FMI log category.
        """
        if self._pythonfmu_host:
            self.log_queue.append(LogMsg(FMI_STATUS[status], category, message))
        else:
            self._fmi_log.append((FMI_STATUS[status], category, message))

    def _check_parameter_ranges(self) -> None:
        """Raise :class:`ParameterError` naming the first parameter outside its documented
        range (the variable's ``min`` and ``max``)."""
        cls = type(self)
        for kind, table in enumerate(self._fmi_tables):
            slots = cls._fmi_parameter_slots[kind]
            low, high = cls._fmi_bounds[kind][:, slots]
            values = table[slots]
            outside = np.flatnonzero(~((values >= low) & (values <= high)))
            if outside.size:
                k = int(slots[outside[0]])
                var = next(v for v in cls.variables if v.name == cls._fmi_names[kind][k])
                value = float(table[k]) if kind == 0 else int(table[k])
                if var.minimum is None and var.maximum is None:
                    raise ParameterError(var.name, f"must be finite and of magnitude at most "
                                         f"{VALUE_LIMIT:g}", value)
                raise ParameterError(var.name, f"must lie in {var.range_text()}", value)

    # ------------------------------------------------------------------ called by the binary
    def _fmi_enter_initialization(self) -> None:
        pass

    def _fmi_exit_initialization(self) -> None:
        self._check_parameter_ranges()
        self.validate_parameters()
        self.compute_initial()
        self._initialized = True

    def _fmi_terminate(self) -> None:
        pass

    def _fmi_reset(self) -> None:
        for table, start in zip(self._fmi_tables, self._fmi_start):
            table[...] = start
        self._fmi_input_derivatives[...] = 0.0
        self._fmi_real_bounds[...] = type(self)._fmi_bounds[0]
        self._initialized = False
        self.allocate()

    # ------------------------------------------------------------------ FMU state
    def _state_arrays(self) -> list[tuple[str, np.ndarray]]:
        return (list(zip(_TABLE_NAMES, self._fmi_tables))
                + [(_DERIVATIVES, self._fmi_input_derivatives)]
                + [(name, np.ascontiguousarray(operator.attrgetter(name)(self)))
                   for name in self.state_attributes])

    def _fmi_get_state(self, mode: int, time: float) -> bytes:
        arrays = self._state_arrays()
        header = {
            "format": _STATE_FORMAT, "model": type(self).__name__, "guid": self._fmi_guid,
            "mode": int(mode), "time": float(time), "initialized": self._initialized,
            "arrays": [[name, a.dtype.str, list(a.shape)] for name, a in arrays],
            "extra": self.extra_state() if self._initialized else {},
        }
        text = json.dumps(header, allow_nan=False).encode()
        body = b"".join([_STATE_MAGIC, struct.pack("<Q", len(text)), text]
                        + [a.tobytes() for _, a in arrays])
        return body + hashlib.sha256(body).digest()

    def _parse_state(self, blob: bytes) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """Header and arrays of a state blob, validated completely; ``ValueError`` if bad."""
        data = bytes(blob)
        start = len(_STATE_MAGIC) + 8
        if not data.startswith(_STATE_MAGIC) or len(data) < start + _CHECKSUM_SIZE:
            raise ValueError("not an FMU state of this project")
        data, checksum = data[:-_CHECKSUM_SIZE], data[-_CHECKSUM_SIZE:]
        if hashlib.sha256(data).digest() != checksum:
            raise ValueError("the FMU state is corrupted (its checksum does not match)")
        (size,) = struct.unpack_from("<Q", data, len(_STATE_MAGIC))
        if size > len(data) - start:
            raise ValueError("truncated FMU state")
        try:
            header = json.loads(data[start:start + size])
        except ValueError:
            raise ValueError("FMU state header is not valid JSON") from None
        keys = {"format", "model", "guid", "mode", "time", "initialized", "arrays", "extra"}
        if not isinstance(header, dict) or set(header) != keys:
            raise ValueError("FMU state header has the wrong fields")
        if header["format"] != _STATE_FORMAT:
            raise ValueError(f"FMU state format {header['format']!r} is not {_STATE_FORMAT}")
        if header["model"] != type(self).__name__ or header["guid"] != self._fmi_guid:
            raise ValueError(f"the FMU state belongs to another FMU ({header['model']!r}, "
                             f"GUID {header['guid']!r})")
        mode, time, initialized = header["mode"], header["time"], header["initialized"]
        if (type(mode) is not int or not 0 <= mode < len(_MODES)
                or type(initialized) is not bool or initialized != (mode >= 2)):
            raise ValueError(f"FMU state has an invalid mode {mode!r}")
        if type(time) not in (int, float) or not math.isfinite(time):
            raise ValueError(f"FMU state has an invalid time {time!r}")
        if not isinstance(header["extra"], dict):
            raise ValueError("FMU state has invalid extra values")
        _check_extra_values(header["extra"])
        current = self._state_arrays()
        entries = header["arrays"]
        if (not isinstance(entries, list) or len(entries) != len(current)
                or any(not isinstance(e, list) or len(e) != 3 for e in entries)):
            raise ValueError("FMU state holds the wrong arrays")
        arrays: dict[str, np.ndarray] = {}
        offset = start + size
        for (name, dtype, shape), (want_name, now) in zip(entries, current):
            if name != want_name or dtype != now.dtype.str:
                raise ValueError(f"FMU state array {name!r} ({dtype!r}) where {want_name!r} "
                                 f"({now.dtype.str}) is expected")
            if (not isinstance(shape, list) or len(shape) != now.ndim
                    or any(type(n) is not int or n < 0 for n in shape)
                    or (name in (*_TABLE_NAMES, _DERIVATIVES) and tuple(shape) != now.shape)):
                raise ValueError(f"FMU state array {name!r} has the wrong shape {shape!r}")
            nbytes = int(np.prod(shape, dtype=np.int64)) * now.dtype.itemsize
            if offset + nbytes > len(data):
                raise ValueError("truncated FMU state")
            value = np.frombuffer(data, dtype=now.dtype, count=nbytes // now.dtype.itemsize,
                                  offset=offset).reshape(shape).copy()
            offset += nbytes
            if (value.dtype.kind == "f" and name not in _TABLE_NAMES  # named below
                    and not np.all(np.abs(value) <= VALUE_LIMIT)):
                raise ValueError(f"FMU state array {name!r} holds a value that is not finite "
                                 f"or beyond {VALUE_LIMIT:g}")
            arrays[name] = value
        if offset != len(data):
            raise ValueError("FMU state has trailing bytes")
        self._check_table_bounds(arrays)
        if self._initialized and initialized:
            for kind, (name, table) in enumerate(zip(_TABLE_NAMES, self._fmi_tables)):
                slots = self._fmi_parameter_slots[kind]
                saved = arrays[name]
                differ = slots[saved[slots] != table[slots]]
                if differ.size:
                    k = differ[0]
                    raise ValueError(f"the FMU state was saved with other parameter values "
                                     f"({self._fmi_names[kind][k]} = {saved[k]!r}, this "
                                     f"instance has {table[k]!r})")
        return header, arrays

    def _check_table_bounds(self, arrays: Mapping[str, np.ndarray]) -> None:
        """Raise ``ValueError`` naming the first table value of a state outside its range."""
        bounds = (self._fmi_real_bounds, *type(self)._fmi_bounds[1:])
        for kind, (name, (low, high)) in enumerate(zip(_TABLE_NAMES, bounds)):
            values = arrays[name]
            outside = np.flatnonzero(~((values >= low) & (values <= high)))
            if outside.size:
                k = int(outside[0])
                raise ValueError(f"the FMU state's {self._fmi_names[kind][k]} = "
                                 f"{values[k]!r} lies outside [{low[k]:.6g}, {high[k]:.6g}]")

    def _apply_state(self, header: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> None:
        tables = dict(zip(_TABLE_NAMES, self._fmi_tables))

        def write_tables() -> None:
            for name, table in tables.items():
                table[...] = arrays[name]
            self._fmi_input_derivatives[...] = arrays[_DERIVATIVES]

        write_tables()
        if not header["initialized"]:
            self._initialized = False
            self._fmi_real_bounds[...] = type(self)._fmi_bounds[0]
            self.allocate()
            return
        if not self._initialized:  # a state restored into a fresh instance: build its model
            self._check_parameter_ranges()
            self.validate_parameters()
            self.compute_initial()
            self._initialized = True
            self._check_table_bounds(arrays)  # the model's own ranges
            write_tables()
        for name in self.state_attributes:
            owner_path, _, attr = name.rpartition(".")
            owner = operator.attrgetter(owner_path)(self) if owner_path else self
            current = getattr(owner, attr, None)
            new = arrays[name]
            if isinstance(current, np.ndarray) and current.shape == new.shape:
                current[...] = new  # in place: views of the array stay valid
            else:
                setattr(owner, attr, new)
        self.restore_extra_state(header["extra"])
        self.on_state_restored()

    def _fmi_set_state(self, blob: bytes, mode: int, time: float) -> tuple[int, float]:
        header, arrays = self._parse_state(blob)
        snapshot = self._fmi_get_state(mode, time)
        try:
            self._apply_state(header, arrays)
        except Exception:
            self._apply_state(*self._parse_state(snapshot))  # the instance as it was
            raise
        return header["mode"], float(header["time"])


    # ------------------------------------------------------------------ pythonfmu's binary
    # The same FMI behaviour where pythonfmu's binary lets the slave decide (an input or a
    # step outside the ranges is fmi2Discard, the state unchanged); its binary turns every
    # exception into fmi2Fatal and has no input derivatives.
    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        self._pythonfmu_time = float(start_time)

    def enter_initialization_mode(self) -> None:
        self._fmi_enter_initialization()
        self._pythonfmu_mode = _MODES.index("Initialization")

    def exit_initialization_mode(self) -> None:
        self._fmi_exit_initialization()
        self._pythonfmu_mode = _MODES.index("Step")

    def terminate(self) -> None:
        self._fmi_terminate()
        self._pythonfmu_mode = _MODES.index("Terminated")

    def do_step(self, current_time: float, step_size: float) -> bool:
        cls = type(self)
        reals = self._fmi_tables[0]
        low, high = self._fmi_real_bounds
        inputs = cls._fmi_real_inputs
        bad = inputs[~((reals[inputs] >= low[inputs]) & (reals[inputs] <= high[inputs]))]
        if bad.size:
            i = int(bad[0])
            self.log(f"fmi2DoStep: input '{cls._fmi_names[0][i]}' = {reals[i]!r} lies "
                     f"outside its range [{low[i]:.6g}, {high[i]:.6g}] at t = "
                     f"{current_time!r} s; step rejected, state unchanged", "warning",
                     "logStatusWarning")
            return False
        before = reals.copy()
        try:
            accepted = self.advance(current_time, step_size) is not False
        except (ArithmeticError, RuntimeWarning):
            accepted = False
        if not (accepted and np.all((reals >= low) & (reals <= high))):
            reals[...] = before
            self.discard_step()
            self.log(f"fmi2DoStep: the step from t = {current_time!r} s with h = {step_size!r} s "
                     "was rejected or left a range; state unchanged", "warning",
                     "logStatusWarning")
            return False
        self._pythonfmu_time = current_time + step_size
        return True

    def _slot(self, kind: int, vr: int) -> int:
        """The slot in table ``kind`` of value reference ``vr`` (:meth:`value_reference`)."""
        names = type(self)._fmi_names
        slot = vr - sum(len(n) for n in names[:kind])
        if not 0 <= slot < len(names[kind]):
            raise ValueError(f"no {_TYPES[kind]} variable has value reference {vr}")
        return slot

    def _get(self, kind: int, vrs: Iterable[int], convert: Any) -> list[Any]:
        table = self._fmi_tables[kind]
        return [convert(table[self._slot(kind, vr)]) for vr in vrs]

    def _set(self, kind: int, vrs: Iterable[int], values: Iterable[Any]) -> None:
        cls = type(self)
        stepping = self._pythonfmu_mode >= _MODES.index("Step")
        for vr, value in zip(vrs, values):
            slot = self._slot(kind, vr)
            if not cls._fmi_access[kind][slot] & (_SET_STEPPING if stepping else _SET_BEFORE_STEP):
                raise ValueError(f"variable '{cls._fmi_names[kind][slot]}' cannot be set in "
                                 f"{_MODES[self._pythonfmu_mode]} mode")
            self._fmi_tables[kind][slot] = value

    def get_real(self, vrs: list[int]) -> list[float]:
        return self._get(0, vrs, float)

    def get_integer(self, vrs: list[int]) -> list[int]:
        return self._get(1, vrs, int)

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return self._get(2, vrs, bool)

    def get_string(self, vrs: list[int]) -> list[str]:
        if vrs:
            raise ValueError("this FMU has no String variables")
        return []

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        self._set(0, vrs, values)

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._set(1, vrs, values)

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._set(2, vrs, [int(bool(v)) for v in values])

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        self.get_string(vrs)

    def _get_fmu_state(self) -> bytes:
        return self._fmi_get_state(self._pythonfmu_mode, self._pythonfmu_time)

    def _set_fmu_state(self, state: bytes) -> None:
        self._pythonfmu_mode, self._pythonfmu_time = self._fmi_set_state(
            state, self._pythonfmu_mode, self._pythonfmu_time)

    @staticmethod
    def _fmu_state_to_bytes(state: bytes) -> bytes:
        return bytes(state)

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> bytes:
        return bytes(state)

    def to_xml(self, model_options: Mapping[str, str] | None = None) -> Any:
        """The project's modelDescription (:data:`PYTHONFMU_DESCRIPTION_FILE` in the resources,
        written by the build) for pythonfmu's builder, which then sets its binary's capability
        flags on ``<CoSimulation>``."""
        from xml.etree.ElementTree import fromstring

        return fromstring((Path(self.resources) / PYTHONFMU_DESCRIPTION_FILE).read_bytes())

def _check_extra_values(value: Any) -> None:
    """Raise ``ValueError`` if a float in the JSON values ``value`` is not finite or beyond
    :data:`VALUE_LIMIT` (integers, such as random-generator states, are not bounded)."""
    if isinstance(value, float):
        if not abs(value) <= VALUE_LIMIT:
            raise ValueError(f"the FMU state holds the value {value!r}, beyond {VALUE_LIMIT:g}")
    elif isinstance(value, dict):
        for item in value.values():
            _check_extra_values(item)
    elif isinstance(value, list):
        for item in value:
            _check_extra_values(item)


class AlgorithmSlave:
    """A slave around a discrete-time algorithm object (the drive and sense electronics).

    A mixin before :class:`GyroSlaveBase`. Subclasses set ``algorithm_class``: a class with
    ``INTERFACE`` (a ``reduced_order.signals.Interface``: description, parameters, inputs and
    outputs in the algorithm's order) and ``from_parameters(dict)`` returning an object with
    ``state`` and ``outputs`` arrays, updated in place, and ``step(h, *inputs)``; and
    ``readout_class`` (``reduced_order.models.readout.Readout``), which steps the algorithm
    behind the readout noise of the FMU's noise parameters. The build ships
    ``<ClassName>_defaults.json`` beside the slave module: the parameter start values,
    ``"_noise"`` (the noise parameters' start values), ``"_experiment"`` (the
    :class:`DefaultExperiment` fields) and ``"_version"``. The description, the variables, the
    default experiment and the version are derived from these. The algorithm's outputs are the
    FMU's output slots (a view of the Real table); its state ``_x`` and the readout's noise
    streams are part of the FMU state.
    """

    algorithm_class: ClassVar[Any] = None
    readout_class: ClassVar[Any] = None
    #: the noise parameters (``noise_enabled``, ``noise_seed``, ``pickoff_noise``, ...;
    #: defaults ``"_noise"`` in the defaults file)
    noise_parameters: ClassVar[tuple[Any, ...]] = ()
    defaults: ClassVar[Mapping[str, Any]] = {}
    state_attributes = ("_x",)

    def __init_subclass__(cls, **kwargs: Any) -> None:
        if cls.algorithm_class is not None:
            cls.defaults = build_defaults(sys.modules[cls.__module__].__file__,
                                          f"{cls.__name__}_defaults.json")
            interface = cls.algorithm_class.INTERFACE
            cls.description = interface.description
            cls.version = cls.defaults["_version"]
            cls.variables = (declare(interface.parameters, "parameter", start=cls.defaults)
                             + declare(cls.noise_parameters, "parameter",
                                       start=cls.defaults["_noise"])
                             + declare(interface.inputs, "input", start=0.0, array="_u")
                             + declare(interface.outputs, "output", array="_y", depends_on=()))
            cls.default_experiment = DefaultExperiment(**cls.defaults["_experiment"])
        super().__init_subclass__(**kwargs)

    def allocate(self) -> None:
        self._x = np.zeros(0)
        self._algorithm = None
        self._readout = None

    def _noise_value(self, name: str) -> float:
        """A noise parameter's value (0 when this FMU does not have it)."""
        return float(getattr(self, name)) if name in self._fmi_layout else 0.0

    def _make(self) -> Any:
        p = {name: getattr(self, name) for name in self.algorithm_class.PARAMETERS}
        return self.algorithm_class.from_parameters(p)  # ValueError names the parameter

    def validate_parameters(self) -> None:
        self._make()  # the ranges are checked; the algorithm checks its relations

    def compute_initial(self) -> None:
        algorithm = self._make()
        self._y[...] = algorithm.outputs
        algorithm.outputs = self._y  # the algorithm writes the FMU's output slots in place
        self._algorithm = algorithm
        self._x = algorithm.state
        self._readout = self.readout_class(
            algorithm, noise_seed=self.noise_seed if self.noise_enabled else None,
            pickoff_noise=self.pickoff_noise, flicker_corner=self._noise_value("flicker_corner"),
            adc_lsb=self._noise_value("adc_lsb"))

    def on_state_restored(self) -> None:
        if self._x is not self._algorithm.state:  # _apply_state replaced it: wrong shape
            raise ValueError(f"the FMU state has {self._x.size} internal states, "
                             f"this instance {self._algorithm.state.size}")

    def advance(self, current_time: float, step_size: float) -> bool:
        self._readout.step(step_size, self._u.tolist())
        return True

    def discard_step(self) -> None:
        self._readout.undo()

    def extra_state(self) -> dict[str, Any]:
        return self._readout.state()

    def restore_extra_state(self, values: Mapping[str, Any]) -> None:
        self._readout.restore(values)
