"""The closed-loop experiment of the demo: drive start-up, lock, then a rate step on each sense
axis.

One run per sense mode (``"open_loop"``, ``"force_rebalance"``)::

    t = 0           drive electronics start with the NCO detuned by nco_offset, resonator at rest
    [0, t_first)    PLL lock and AGC settling; the last lock_window_s: lock, amplitude, bias
    t_first         rate_2 steps to rate_step (stays on)
    t_second        rate_3 steps to rate_step
    t_end           end

:func:`run_experiment` runs it with the FMUs (``backend="fmu"``) or with the same code
in-process (``backend="python"``) and returns the record and its analysis
(:func:`system_examples.loop_analysis.analyse`) next to the python-control predictions.

Any design (``design=``, default preset ``paper``): the plant is its reduced-order model and the
electronics are designed for it (:func:`design_model`, cached per design and step); the FMUs,
built with the paper defaults, get every design field and loop parameter at instantiation.

Imperfect device: with ``imperfect=`` (:func:`imperfect_setup`: tether deviations,
e.g. :data:`DEFAULT_PERTURBATIONS`) the plant is the reduced-order model of that device
(:func:`reduced_order.models.reductors.imperfect_modal_model`; MemsGyro.fmu gets the
``tether<j>_...`` parameters), the electronics are designed for it
(:func:`reduced_order.analysis.loops.design_electronics`, calibrated with its in-phase scale
factor) and
the run's zero-rate quadrature and in-phase outputs, scale factors and cross-axis ratios are
compared with :func:`reduced_order.analysis.sense_chain.imperfect_sense_prediction` in the run's
sense mode (``analysis["imperfect"]``; in force rebalance the predicted cross-axis ratio and
in-phase bias are ~0: nulling the tilt motion removes the elastic tilt-tilt path, and the quadrature
estimate becomes the rebalanced quadrature torque per ``g a w``).

Geometric nonlinearity: with ``geometric_nonlinearity=True`` (or an :class:`ImperfectSetup`
made with it) MemsGyro.fmu (or the in-process plant) gets the tethers' stretching
(``geometric_nonlinearity``), and the electronics are designed at the operating point of the
setpoint (:func:`reduced_order.analysis.loops.design_electronics` with ``nonlinearity``: the NCO
starts ``nco_offset`` from ``f_D(a)``, the calibration is the operating point's); the
electronics FMUs get ``geometric_nonlinearity`` too (every calibration is set explicitly, so it
only records the choice). The analysis measures the lock against ``f_D(a)``; the communication
step stays ``1 / (N f_drive)`` of MemsGyro.fmu's linear ``f_drive``.

:data:`IMPERFECT_EXPERIMENT` starts the rate steps later (30 ms) than the default: with
2.4 rad/s of quadrature, the PLL's decaying phase error (about 5e-5 rad at 15-20 ms, 1e-6 rad
after 25 ms) would leak ``quadrature x phase error`` into the in-phase channels of the zero-rate
window, a 2.6 % error of the 1.4 % cross-axis ratio. With the stretching the phase error decays
more slowly (-1.6e-5 rad at 25-30 ms): the AGC's slow amplitude tail drifts the hardened
drive's frequency and the PLL lags the drift. The predictions then use the mechanics at the
operating point with the ``2 f_D`` modulation (:attr:`ImperfectSetup.prediction_model`,
:attr:`ImperfectSetup.modulation`), and the quadrature-control bias the window's phase error
(:func:`system_examples.quadrature_study.compare_quadrature_control`).
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from reduced_order.analysis.sense_chain import SensePrediction, imperfect_sense_prediction
from reduced_order.constants import MIN_STEPS_PER_DRIVE_PERIOD, STEPS_PER_DRIVE_PERIOD
from reduced_order.models.electronics import (
    DRIVE_OUTPUTS,
    SENSE_OUTPUTS,
    DriveElectronics,
    SenseElectronics,
)
from reduced_order.models.modal_model import communication_step
from reduced_order.physics.design import Design
from reduced_order.signals import TETHER_DEVIATION_FIELDS

from .closed_loop import ClosedLoop, SimResult
from .loop_analysis import analyse
from .profiles import RateProfile, step_pair
from .units import (
    DRIVE_INPUTS,
    PLANT_INPUTS,
    PLANT_OUTPUTS,
    SENSE_INPUTS,
    FmuUnit,
    PythonElectronics,
    PythonPlant,
)

__all__ = ["MODES", "FMU_NAMES", "Experiment", "design_or_paper", "design_model", "paper_design",
           "fmu_paths", "run_experiment", "DEFAULT_PERTURBATIONS", "IMPERFECT_EXPERIMENT",
           "ImperfectSetup", "imperfect_setup", "compare_imperfect"]

MODES = ("open_loop", "force_rebalance")
FMU_NAMES = {"plant": "MemsGyro.fmu", "drive": "DriveElectronics.fmu",
             "sense": "SenseElectronics.fmu", "sensor": "GyroSensor.fmu"}


@dataclass(frozen=True)
class Experiment:
    """Timing and sizes of the experiment (SI).

    Attributes
    ----------
    t_first, t_second, t_end : float
        Rate step on E2, rate step on E3, end [s].
    rate_step : float
        Size of both rate steps [rad/s].
    nco_offset : float
        Relative detuning of the NCO's free-running frequency from the drive resonance at
        start (the PLL must pull it in).
    steps_per_period : int
        Communication steps per drive period (``h = 1 / (steps_per_period f_drive)``).
    settle_s : float
        Time after a rate step before its scale-factor window [s].
    lock_window_s : float
        Zero-rate window before the first step [s].
    """

    t_first: float = 0.020
    t_second: float = 0.050
    t_end: float = 0.080
    rate_step: float = 1.0
    nco_offset: float = 0.002
    steps_per_period: int = STEPS_PER_DRIVE_PERIOD
    settle_s: float = 0.015
    lock_window_s: float = 0.005

    def __post_init__(self) -> None:
        if not 0.0 < self.lock_window_s < self.t_first < self.t_second < self.t_end:
            raise ValueError("need 0 < lock_window_s < t_first < t_second < t_end")
        if not (self.t_second - self.t_first > self.settle_s
                and self.t_end - self.t_second > self.settle_s):
            raise ValueError("each step segment must be longer than settle_s")
        if not (math.isfinite(self.rate_step) and self.rate_step != 0.0):
            raise ValueError("rate_step must be a non-zero finite rate [rad/s]")
        if not abs(self.nco_offset) < 0.02:
            raise ValueError("nco_offset must be below 2 % (the PLL's pull-in range)")
        if (int(self.steps_per_period) != self.steps_per_period
                or self.steps_per_period < MIN_STEPS_PER_DRIVE_PERIOD):
            raise ValueError(f"steps_per_period must be an integer >= {MIN_STEPS_PER_DRIVE_PERIOD}")

    def profile(self) -> RateProfile:
        """The rate-table profile: steps of :attr:`rate_step` on E2, then on E3."""
        return step_pair(self.t_first, self.t_second, self.rate_step)

    def shortened(self, factor: float) -> Experiment:
        """The same experiment with every time scaled by ``factor``.

        Parameters
        ----------
        factor : float
            Scale of the times [1].
        """
        d = asdict(self)
        for k in ("t_first", "t_second", "t_end", "settle_s", "lock_window_s"):
            d[k] = d[k] * factor
        return Experiment(**d)


#: default tether deviations of the demo's imperfect device (``gyro-fmu coupled --perturb``
#: grammar): tilt split 45 Hz, principal axes at +32.5 deg, quadrature 1.42 / 2.42 rad/s
#: (81 / 139 deg/s) on the rate_2 / rate_3 outputs, cross-axis -1.38 % both ways
DEFAULT_PERTURBATIONS = ("tether1.width=-0.5%", "tether2.angle=0.3deg", "tether3.skew=0.005deg",
                         "tether2.skew=0.003deg")
#: the imperfect run: rate steps at 30 and 55 ms (PLL phase error settled, see the module
#: docstring), end at 80 ms (the default run's length)
IMPERFECT_EXPERIMENT = Experiment(t_first=0.030, t_second=0.055, t_end=0.080)

_DESIGN_CACHE: dict[Any, Any] = {}


def design_or_paper(design: Design | None) -> Design:
    """``design``, or preset ``paper`` for ``None``.

    Parameters
    ----------
    design : Design or None
        The device.
    """
    from reduced_order import preset

    return preset("paper") if design is None else design


def design_model(design: Design | None = None,
                 steps_per_period: int = STEPS_PER_DRIVE_PERIOD,
                 geometric_nonlinearity: bool = False):
    """(model, electronics design) of a symmetric device (cached per design, step and option;
    python-control).

    Parameters
    ----------
    design : Design, optional
        The device (default: preset ``paper``).
    steps_per_period : int
        Communication steps per drive period of the loop designs [1].
    geometric_nonlinearity : bool
        Design the electronics at the operating point of the tethers' stretching
        (:func:`reduced_order.analysis.loops.design_electronics` with ``nonlinearity``; the
        model stays the linear one, the design's ``model`` is the one at the operating point).
    """
    design = design_or_paper(design)
    key = (design, int(steps_per_period), bool(geometric_nonlinearity))
    if key not in _DESIGN_CACHE:
        from reduced_order import symmetric_modal_model
        from reduced_order.analysis.loops import design_electronics

        model = symmetric_modal_model(design)
        _DESIGN_CACHE[key] = (model, design_electronics(
            model, step=model.communication_step(key[1]),
            nonlinearity=_terms(design) if key[2] else None))
    return _DESIGN_CACHE[key]


def _terms(design: Design):
    """The stretching terms of ``design`` (MemsGyro.fmu's ``geometric_nonlinearity``)."""
    from reduced_order.models.geometric_nonlinearity import geometric_nonlinearity

    return geometric_nonlinearity(design)


def paper_design(steps_per_period: int = STEPS_PER_DRIVE_PERIOD):
    """(model, electronics design) of preset ``paper`` (:func:`design_model`, cached).

    Parameters
    ----------
    steps_per_period : int
        Communication steps per drive period of the loop designs [1].
    """
    return design_model(None, steps_per_period)


@dataclass(frozen=True)
class ImperfectSetup:
    """An imperfect device, its reduced-order model and electronics designed for it.

    Attributes
    ----------
    specs : tuple of str
        The deviations as ``--perturb`` specs (empty if given as :class:`TetherDeviation`).
    deviations : tuple of 4 TetherDeviation
    device : reduced_order.physics.imperfect_device.ImperfectDevice
    model : reduced_order.ModalModel
        :func:`~reduced_order.models.reductors.imperfect_modal_model` of the device.
    design : reduced_order.analysis.loops.ElectronicsDesign
        :func:`~reduced_order.analysis.loops.design_electronics` of ``model`` at its
        communication step ``h = 1 / (steps f_drive)``
        (:meth:`~reduced_order.models.modal_model.ModalModel.communication_step`).
    f_drive : float
        Coupled drive frequency [Hz] (MemsGyro.fmu's ``f_drive``,
        :attr:`~reduced_order.models.modal_model.ModalModel.drive_frequency_hz`).
    """

    specs: tuple[str, ...]
    deviations: tuple
    device: Any
    model: Any
    design: Any
    f_drive: float

    @property
    def nominal(self) -> Design:
        """The nominal (symmetric) design the deviations apply to."""
        return self.device.design

    @property
    def geometric_nonlinearity(self) -> bool:
        """Whether the plant has the tethers' stretching (the electronics are designed at its
        operating point)."""
        return self.design.operating_point is not None

    @property
    def modulation(self) -> Any:
        """With the tethers' stretching: the ``2 f_D`` stiffness amplitudes ``K_2`` per coordinate
        (:func:`~reduced_order.models.operating_point.modulation_stiffness`) [N m/rad, ...,
        N/m]; else None."""
        if not self.geometric_nonlinearity:
            return None
        from reduced_order.models.operating_point import modulation_stiffness

        return modulation_stiffness(self.model, self.design.operating_point)

    @property
    def prediction_model(self):
        """The mechanics of the predictions: the model at the operating point with the
        stretching (mean stiffening; :attr:`modulation` beside it), else :attr:`model`."""
        return self.design.model if self.geometric_nonlinearity else self.model

    def plant_parameters(self) -> dict[str, float]:
        """MemsGyro.fmu parameters: the nominal design's fields
        (:meth:`~reduced_order.physics.design.Design.parameter_values`) and
        ``tether<j>_d_length ... tether<j>_skew`` (SI, rad)."""
        return {**self.nominal.parameter_values(),
                **{name: float(getattr(self.deviations[j - 1], field))
                   for name, j, field in TETHER_DEVIATION_FIELDS}}

    def prediction(self, scale_factor: float | None = None, rate_step: float = 1.0,
                   mode: str = "open_loop", rebalance_scale_factor: float | None = None
                   ) -> SensePrediction:
        """:func:`reduced_order.analysis.sense_chain.imperfect_sense_prediction` for this device.

        Parameters
        ----------
        scale_factor : float, optional
            Calibration of the sense electronics [rad per rad/s] (default: :attr:`design`'s).
        rate_step : float
            Size of the rate steps [rad/s].
        mode : {"open_loop", "force_rebalance"}
            Sense mode.
        rebalance_scale_factor : float, optional
            Force-rebalance calibration [N m s/rad] (default: :attr:`design`'s).
        """
        sp = self.design.sense_parameters()
        sf = sp["scale_factor"] if scale_factor is None else scale_factor
        k = (sp["rebalance_scale_factor"] if rebalance_scale_factor is None
             else rebalance_scale_factor)
        # with the stretching: the mechanics at the operating point (mean stiffening) and the
        # 2 f_D modulation
        return imperfect_sense_prediction(self.prediction_model, self.design.amplitude, sf,
                                          rate_step, device=self.device, mode=mode,
                                          rebalance_scale_factor=k, modulation=self.modulation)

    def describe(self) -> dict[str, Any]:
        """JSON-ready description (specs, deviations, coupled frequencies)."""
        f = self.model.coupled_frequencies_hz()
        return {"perturbations": list(self.specs),
                "deviations": [{"tether": j, **d.to_dict()}
                               for j, d in enumerate(self.deviations, start=1)],
                "f_drive_hz": self.f_drive, "tilt_low_hz": float(f[1]),
                "tilt_high_hz": float(f[2]), "tilt_split_hz": float(f[2] - f[1])}


_IMPERFECT_CACHE: dict[Any, ImperfectSetup] = {}


def imperfect_setup(perturbations=DEFAULT_PERTURBATIONS,
                    steps_per_period: int = STEPS_PER_DRIVE_PERIOD,
                    design: Design | None = None,
                    geometric_nonlinearity: bool = False) -> ImperfectSetup:
    """The imperfect device of ``perturbations`` with electronics designed for it (cached per
    deviations, step, design and option).

    Parameters
    ----------
    perturbations : sequence of str or of 4 TetherDeviation
        ``--perturb`` specs (:func:`reduced_order.physics.imperfect_tethers.parse_perturbations`,
        e.g. :data:`DEFAULT_PERTURBATIONS`, parsed against ``design``) or the four tethers'
        deviations.
    steps_per_period : int
        Communication steps per drive period (the designs' loop delay).
    design : Design, optional
        The nominal device the deviations apply to (default: preset ``paper``).
    geometric_nonlinearity : bool
        The plant has the tethers' stretching (the nominal design's terms): the electronics
        are designed at the operating point of the device.
    """
    from reduced_order.analysis.loops import design_electronics
    from reduced_order.models.reductors import imperfect_modal_model
    from reduced_order.physics.imperfect_device import ImperfectDevice
    from reduced_order.physics.imperfect_tethers import TetherDeviation, parse_perturbations

    items = tuple(perturbations or ())
    design = design_or_paper(design)
    if items and all(isinstance(d, TetherDeviation) for d in items):
        if len(items) != 4:
            raise ValueError(f"need 4 TetherDeviation (one per tether), got {len(items)}")
        specs, devs = (), items
    else:
        specs = tuple(str(s) for s in items)
        devs = parse_perturbations(specs, design)
    if all(d.is_zero() for d in devs):
        raise ValueError("the perturbations leave the device symmetric (no quadrature, "
                         "no cross-axis to compare)")
    key = (devs, int(steps_per_period), design, bool(geometric_nonlinearity))
    if key not in _IMPERFECT_CACHE:
        device = ImperfectDevice(design, devs)
        model = imperfect_modal_model(device)
        _IMPERFECT_CACHE[key] = ImperfectSetup(
            specs, devs, device, model,
            design_electronics(model, step=model.communication_step(steps_per_period),
                               nonlinearity=_terms(design) if key[3] else None),
            model.drive_frequency_hz)
    setup = _IMPERFECT_CACHE[key]
    if setup.specs != specs:
        setup = ImperfectSetup(specs, *(getattr(setup, k) for k in
                                        ("deviations", "device", "model", "design", "f_drive")))
    return setup


def compare_imperfect(analysis: dict[str, Any], prediction: SensePrediction) -> dict[str, Any]:
    """Measured vs predicted figures of a run of an imperfect device (either sense mode).

    Per axis (``"rate_2"``, ``"rate_3"``): ``quadrature_rad_s_measured/predicted`` (zero-rate
    window mean of ``quadrature_<k>_est``), ``bias_rad_s_measured/predicted`` (zero-rate
    in-phase output ``rate_<k>_est``), ``scale_factor_measured/predicted`` and
    ``cross_axis_ratio_measured/predicted`` (change of the other axis' estimate per unit step of
    this axis), each with its ``*_error_relative`` and ``*_error_absolute``; and the
    :func:`reduced_order.analysis.coupled.analyse` figures mapped onto the outputs
    (``quadrature_analyse_rad_s``, ``cross_axis_analyse``).

    Parameters
    ----------
    analysis : dict
        The run's :func:`~system_examples.loop_analysis.analyse` figures.
    prediction : SensePrediction
        The python-control prediction for the same device and sense mode.
    """
    zr, ax_m = analysis["zero_rate"], analysis["axes"]
    ia = prediction.imperfect_analyse
    # Relative error m / p - 1, except where the prediction is near zero: a deviation set that
    # keeps a mirror symmetry (e.g. tether1.width=-1% tether3.width=-1%) predicts zero
    # quadrature and cross-axis, and m / p - 1 would be 0/0 (NaN) or a ratio of round-off
    # residues. Below a floor the error is taken relative to the floor, (m - p) / floor, i.e. an
    # absolute tolerance of limit * floor. The floors are what the experiment resolves:
    # 1e-3 of the rate step for the zero-rate outputs [rad/s] (the demo's bias criterion, the
    # level of the symmetric device's zero-rate residue) and 1e-3 for the dimensionless ratios
    # (ten times finer than the symmetric device's 1 % cross-axis criterion).
    step = next((float(v["step_rad_s"]) for v in ax_m.values() if "step_rad_s" in v), 1.0)
    floors = {"quadrature_rad_s": 1e-3 * abs(step), "bias_rad_s": 1e-3 * abs(step),
              "scale_factor": 1e-3, "cross_axis_ratio": 1e-3}

    def rel(name: str, m: float, p: float) -> float:
        floor = floors[name]
        return m / p - 1.0 if abs(p) >= floor else (m - p) / floor

    axes = {}
    for ax in ("rate_2", "rate_3"):
        k = ax[-1]
        pa = prediction.axes[ax]
        row = {
            "quadrature_rad_s_measured": zr[f"quadrature_{k}_est"],
            "quadrature_rad_s_predicted": prediction.zero_rate[f"quadrature_{k}_est"],
            "bias_rad_s_measured": zr[f"rate_{k}_est"],
            "bias_rad_s_predicted": prediction.zero_rate[f"rate_{k}_est"],
        }
        if ax in ax_m:
            row.update({
                "scale_factor_measured": ax_m[ax]["scale_factor_measured"],
                "scale_factor_predicted": pa.scale_factor,
                "cross_axis_ratio_measured": ax_m[ax]["cross_axis_ratio"],
                "cross_axis_ratio_predicted": pa.cross_axis_ratio,
                "quadrature_change_measured": ax_m[ax]["quadrature_rad_s"] / ax_m[ax]["step_rad_s"],
                "quadrature_change_predicted": pa.quadrature_change,
            })
        for name in ("quadrature_rad_s", "bias_rad_s", "scale_factor", "cross_axis_ratio"):
            if f"{name}_measured" in row:
                m, p = row[f"{name}_measured"], row[f"{name}_predicted"]
                row[f"{name}_error_relative"] = rel(name, m, p)
                row[f"{name}_error_absolute"] = m - p
        if ia is not None:
            row["quadrature_analyse_rad_s"] = ia.quadrature_rad_s[f"quadrature_{k}_est"]
            row["cross_axis_analyse"] = ia.cross_axis[ax]
        axes[ax] = row
    return {"axes": axes, "lock_frequency_hz_predicted": prediction.lock_frequency_hz,
            "lock_frequency_hz_measured": analysis["drive"]["drive_frequency_hz"],
            "scale_factor_calibration": prediction.scale_factor}


def fmu_paths(fmu_dir: str | os.PathLike) -> dict[str, Path]:
    """The three FMU files in ``fmu_dir`` by role.

    Parameters
    ----------
    fmu_dir : str or Path
        Folder with MemsGyro.fmu, DriveElectronics.fmu and SenseElectronics.fmu.
    """
    return {k: Path(fmu_dir) / v for k, v in FMU_NAMES.items()}


def _units(backend: str, mode: str, experiment: Experiment, model, design, fmu_dir,
           imperfect: ImperfectSetup | None = None, quadrature_control: bool = False,
           device: Design | None = None):
    """(plant, drive, sense, f_drive, used parameters) of one run.

    ``model`` and ``design`` (the electronics) are those of ``device`` (default: preset
    ``paper``) or of ``imperfect``; the FMUs get every design field and loop parameter
    explicitly, so FMUs built with the paper defaults run any design. Electronics designed at
    the operating point (``design.operating_point``) make the plant's ``geometric_nonlinearity``
    true and start the NCO ``nco_offset`` from the operating point's drive frequency.
    """
    fr = 1 if mode == "force_rebalance" else 0
    qc = {"quadrature_control": int(bool(quadrature_control))}
    nonlinear = design.operating_point is not None
    terms = None
    if nonlinear:
        terms = _terms(imperfect.nominal if imperfect is not None else design_or_paper(device))
    if backend == "python":
        plant = PythonPlant(model, terms)
        f_drive = plant.f_drive
        dp = design.drive_parameters()
        f_nco = design.model.drive_frequency_hz if nonlinear else f_drive
        dp["f_center"] = f_nco * (1.0 + experiment.nco_offset)
        drive = PythonElectronics(DriveElectronics.from_parameters(dp))
        sp = {**design.sense_parameters(fr), **qc}
        sense = PythonElectronics(SenseElectronics.from_parameters(sp))
        return plant, drive, sense, f_drive, {"drive": dp, "sense": sp}
    if backend != "fmu":
        raise ValueError(f"backend must be 'fmu' or 'python', got {backend!r}")
    paths = fmu_paths(fmu_dir)
    for p in paths.values():
        if not p.is_file():
            raise ValueError(f"missing FMU {p} (run 'gyro-fmu build --out {fmu_dir}')")
    if imperfect is not None:
        plant_parameters = imperfect.plant_parameters()
        f_model = imperfect.f_drive
    else:
        plant_parameters = design_or_paper(device).parameter_values()
        f_model = model.drive_frequency_hz
    if nonlinear:
        plant_parameters = {**plant_parameters, "geometric_nonlinearity": True}
    plant = FmuUnit(paths["plant"], PLANT_INPUTS, PLANT_OUTPUTS, instance_name="gyro",
                    parameters=plant_parameters)
    try:
        f_drive = float(plant.get(["f_drive"])[0])
        if abs(f_drive / f_model - 1.0) > 1e-9:
            raise RuntimeError(f"MemsGyro.fmu f_drive {f_drive!r} Hz differs from the "
                               f"model's {f_model!r} Hz")
        # the electronics designed for the device, every parameter set
        f_nco = design.model.drive_frequency_hz if nonlinear else f_drive
        dpar = {**design.drive_parameters(),
                "f_center": f_nco * (1.0 + experiment.nco_offset)}
        spar = {**design.sense_parameters(fr), **qc}
        drive = FmuUnit(paths["drive"], DRIVE_INPUTS, DRIVE_OUTPUTS, instance_name="drive",
                        parameters=dpar)
        sense = FmuUnit(paths["sense"], SENSE_INPUTS, SENSE_OUTPUTS, instance_name="sense",
                        parameters=spar)
    except Exception:
        plant.close()
        raise
    used = {"drive": dict(zip(DriveElectronics.PARAMETERS, drive.get(DriveElectronics.PARAMETERS))),
            "sense": dict(zip(SenseElectronics.PARAMETERS, sense.get(SenseElectronics.PARAMETERS)))}
    if nonlinear:  # the option of the electronics FMUs (GyroSensor's beside the run)
        for unit in used.values():
            unit["geometric_nonlinearity"] = 1
    return plant, drive, sense, f_drive, used


def run_experiment(mode: str, backend: str = "fmu", experiment: Experiment | None = None,
                   fmu_dir: str | os.PathLike | None = None, progress: bool = False,
                   imperfect: ImperfectSetup | None = None, label: str | None = None,
                   quadrature_control: bool = False, design: Design | None = None,
                   geometric_nonlinearity: bool = False) -> tuple[SimResult, dict[str, Any]]:
    """Run the experiment in one sense mode.

    Parameters
    ----------
    mode : str
        ``"open_loop"`` or ``"force_rebalance"``.
    backend : str
        ``"fmu"`` (fmpy over the three FMUs in ``fmu_dir``) or ``"python"`` (in-process).
    experiment : Experiment, optional
    fmu_dir : path, optional
        Folder with MemsGyro.fmu, DriveElectronics.fmu, SenseElectronics.fmu.
    progress : bool
        Show a progress bar on stderr.
    imperfect : ImperfectSetup, optional
        Run this imperfect device (:func:`imperfect_setup`) with electronics designed for it;
        the analysis gets ``"imperfect"`` (:func:`compare_imperfect`) and
        ``predictions["imperfect"]``
        (:func:`reduced_order.analysis.sense_chain.imperfect_sense_prediction` in the run's
        sense mode).
    label : str, optional
        Progress-bar label (default the mode).
    quadrature_control : bool
        Open loop: the sense electronics null the quadrature channels.
    design : Design, optional
        The (nominal) device (default: preset ``paper``): the plant's design fields and the
        electronics designed for it (:func:`design_model`); with ``imperfect`` the nominal
        device of its deviations (an :class:`ImperfectSetup` must have this one).
    geometric_nonlinearity : bool
        The plant with the tethers' stretching and the electronics designed at its operating
        point (module docstring); with ``imperfect`` its own choice
        (:func:`imperfect_setup`) is used, and this must agree with it.

    Returns
    -------
    (SimResult, dict)
        The record and :func:`~system_examples.loop_analysis.analyse` of it, with the
        ``predictions`` of the loop designs and the parameters used.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    exp = experiment or Experiment()
    device = design
    if imperfect is not None and not isinstance(imperfect, ImperfectSetup):
        imperfect = imperfect_setup(imperfect, exp.steps_per_period, device,
                                    geometric_nonlinearity)
    if imperfect is None:
        model, design = design_model(device, exp.steps_per_period, geometric_nonlinearity)
    else:
        if device is not None and device != imperfect.nominal:
            raise ValueError("design differs from the nominal design of the imperfect setup")
        if geometric_nonlinearity and not imperfect.geometric_nonlinearity:
            raise ValueError("geometric_nonlinearity needs an imperfect setup made with it")
        device = imperfect.nominal
        model, design = imperfect.model, imperfect.design
        if not math.isclose(design.step, communication_step(imperfect.f_drive,
                                                            exp.steps_per_period), rel_tol=1e-9):
            imperfect = imperfect_setup(imperfect.specs or imperfect.deviations,
                                        exp.steps_per_period, device,
                                        imperfect.geometric_nonlinearity)
            model, design = imperfect.model, imperfect.design
    plant, drive, sense, f_drive, used = _units(backend, mode, exp, model, design, fmu_dir,
                                                imperfect, quadrature_control, device)
    try:
        h = communication_step(f_drive, exp.steps_per_period)
        loop = ClosedLoop(plant, drive, sense, exp.profile(), h)
        result = loop.run(exp.t_end, progress=progress, label=f"{label or mode:>15s}")
    finally:
        for u in (sense, drive, plant):
            u.close()
    # the frequency the drive locks to: f_D(a) at the operating point
    f_lock = f_drive if design.operating_point is None else design.model.drive_frequency_hz
    result.meta.update({"mode": mode, "backend": backend, "profile": exp.profile(),
                        "f_drive": f_lock, "parameters": used, "experiment": asdict(exp)})
    preds = {
        "settling_time_s": design.agc.predictions["settling_time_s"],
        "lock_time_s": design.pll.predictions["lock_time_s"],
        "axes": design.sense_predictions(mode),
    }
    analysis = analyse(result, f_drive=f_lock, amplitude_setpoint=design.amplitude,
                       settle_s=exp.settle_s, lock_window_s=exp.lock_window_s).to_dict()
    analysis["predictions"] = preds
    analysis["mode"] = mode
    analysis["backend"] = backend
    analysis["parameters"] = used
    if imperfect is not None:
        result.meta["imperfect"] = imperfect.describe()
        analysis["device"] = imperfect.describe()
        pred = imperfect.prediction(used["sense"]["scale_factor"], exp.rate_step, mode,
                                    used["sense"]["rebalance_scale_factor"])
        analysis["predictions"]["imperfect"] = pred
        analysis["imperfect"] = compare_imperfect(analysis, pred)
    return result, analysis
