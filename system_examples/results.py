"""The demo's typed result: what it measured and predicted, its checks and its files."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from .experiment import Experiment

__all__ = ["Check", "DemoResult"]


@dataclass(frozen=True)
class Check:
    """One acceptance criterion: a relative (or normalised) error against its limit.

    Attributes
    ----------
    value : float
        The error (``|value| <= limit`` passes; a non-finite value fails).
    limit : float
        The limit of :data:`CRITERIA`.
    """

    value: float
    limit: float

    @property
    def passed(self) -> bool:
        """Whether ``|value| <= limit``."""
        return bool(math.isfinite(self.value) and abs(self.value) <= self.limit)

    def to_dict(self) -> dict[str, Any]:
        """``{"value", "limit", "passed"}``."""
        return {"value": self.value, "limit": self.limit, "passed": self.passed}


@dataclass(frozen=True)
class DemoResult:
    """What :func:`run_demo` measured, predicted and wrote (SI units).

    Attributes
    ----------
    figures : dict
        The headline figures: drive lock, amplitude and settling (measured and predicted) and,
        per sense mode and axis, scale factor, cross-axis, zero-rate output, bandwidth
        (see the module docstring for the keys).
    checks : dict of str to Check
        The criteria of :data:`CRITERIA` per mode and axis.
    designs : dict
        The python-control loop designs with their margins.
    runs : dict of str to dict
        The full figures of each symmetric run (:func:`~system_examples.loop_analysis.analyse`).
    runtime : dict of str to dict
        Wall time and speed of each run.
    experiment : Experiment
        Timing and rate steps of the symmetric runs.
    backend : str
        ``"fmu"`` or ``"python"``.
    imperfect : dict or None
        The imperfect device's run: measured vs predicted quadrature, cross-axis, bias, scale
        factor; None when skipped.
    files : dict
        Paths written: ``csv``, ``png`` (lists) and ``json``.
    total_wall_s : float
        Wall time of the whole demo [s].
    sensor : dict or None
        GyroSensor.fmu beside the symmetric runs, and its noise (FMU backend; None otherwise).
    """

    figures: dict[str, Any]
    checks: dict[str, Check]
    designs: dict[str, Any]
    runs: dict[str, dict[str, Any]]
    runtime: dict[str, dict[str, float]]
    experiment: Experiment
    backend: str
    imperfect: dict[str, Any] | None
    files: dict[str, Any]
    total_wall_s: float
    sensor: dict[str, Any] | None = None

    @property
    def passed(self) -> bool:
        """Whether every check passed."""
        return all(c.passed for c in self.checks.values())

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``results.json`` and ``gyro-fmu demo --json``."""
        out = {**self.figures, "checks": {k: c.to_dict() for k, c in self.checks.items()},
               "passed": self.passed, "designs": self.designs, "runs": self.runs,
               "runtime": self.runtime, "experiment": asdict(self.experiment),
               "backend": self.backend, "files": self.files, "total_wall_s": self.total_wall_s}
        if self.imperfect is not None:
            out["imperfect"] = self.imperfect
        if self.sensor is not None:
            out["sensor"] = self.sensor
        return out
