"""The sensor-level Monte Carlo solves each device's modes once: the batch solve of the modes
(:func:`~reduced_order.studies.montecarlo.solve_modal_batch` with ``reduced_models``) gives every
device's reduced-order model, and the study's sensor figures from it equal, bitwise, those of an
independent per-device computation (each device condensed on its own by
:func:`~reduced_order.models.reductors.imperfect_modal_model`).
"""

from __future__ import annotations

import numpy as np
import pytest

from reduced_order.models.reductors import imperfect_modal_model, symmetric_modal_model
from reduced_order.physics.imperfect_device import ImperfectDevice
from reduced_order.physics.imperfect_tethers import DEVIATION_FIELDS, deviations_from_arrays
from reduced_order.studies import montecarlo
from reduced_order.studies.distributed import run_batch
from reduced_order.studies.montecarlo import (
    Tolerances,
    sample_device_deviations,
    solve_modal_batch,
)
from reduced_order.studies.sensor_figures import SENSOR_FIGURES, sensor_figures

#: every deviation field sampled, normal: the widest spread of the reduction's inputs
ALL_FIELDS = Tolerances(width=0.1e-6, skew=0.01, length=0.2e-6, thickness=0.05e-6, angle=2e-3,
                        distribution="normal")
MATRICES = ("mass_matrix", "damping_matrix", "stiffness_matrix", "inertial_participation")
SCALARS = ("g", "g23", "g_rigid", "bounce_participation")


def _own_model(design, dev, j, drive_hz):
    """Sample ``j``'s reduced model condensed on its own at ``2 pi drive_hz``."""
    device = ImperfectDevice(design, deviations_from_arrays(dev, j))
    return imperfect_modal_model(device, 2.0 * np.pi * drive_hz)


def _assert_same_model(a, b):
    for name in MATRICES:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    for name in SCALARS:
        assert getattr(a, name) == getattr(b, name), name


@pytest.mark.parametrize("tolerances", [Tolerances(), ALL_FIELDS], ids=["default", "all_fields"])
def test_batch_models_are_bitwise_each_devices_own_reduction(paper_design, tolerances):
    dev = sample_device_deviations(11, range(12), tolerances)
    cols = solve_modal_batch(paper_design, dev, reduced_models=True)
    assert list(cols["status"]) == ["ok"] * 12
    nominal = symmetric_modal_model(paper_design)
    for j, model in enumerate(cols["model"]):
        own = _own_model(paper_design, dev, j, cols["drive_hz"][j])
        _assert_same_model(model, own)
        assert model.is_coupled  # an imperfect device: quadrature and cross-axis couplings
        # condensed at the drive frequency: the reduced model's coupled drive frequency is the
        # exact one to the reduction's second-order accuracy
        assert model.coupled_frequencies_hz()[0] == pytest.approx(cols["drive_hz"][j],
                                                                  rel=1e-9)
        assert not np.array_equal(model.stiffness_matrix, nominal.stiffness_matrix)


def test_models_leave_the_modal_figures_unchanged(paper_design):
    dev = sample_device_deviations(5, range(10), ALL_FIELDS)
    plain = solve_modal_batch(paper_design, dev)
    with_models = solve_modal_batch(paper_design, dev, reduced_models=True)
    assert "model" not in plain
    for name, values in plain.items():
        assert np.array_equal(values, with_models[name]), name


def test_symmetric_device_gets_the_nominal_model(paper_design):
    dev = sample_device_deviations(2, range(3), Tolerances())
    for name in DEVIATION_FIELDS:
        dev[name][1] = 0.0
    cols = solve_modal_batch(paper_design, dev, reduced_models=True)
    assert cols["model"][1] is symmetric_modal_model(paper_design)
    assert cols["model"][0] is not symmetric_modal_model(paper_design)


def test_a_batch_solved_sample_by_sample_still_gives_the_models(paper_design):
    """A bad device makes the batch raise: every sample is then solved (and reduced) alone."""
    dev = sample_device_deviations(4, range(4), Tolerances())
    dev["width"][2, 0] = -2.0 * paper_design.tether_width  # an impossible tether
    cols = solve_modal_batch(paper_design, dev, reduced_models=True)
    assert list(cols["status"]) == ["ok", "ok", "failed", "ok"]
    assert cols["model"][2] is None
    for j in (0, 1, 3):
        _assert_same_model(cols["model"][j], _own_model(paper_design, dev, j,
                                                        cols["drive_hz"][j]))


def _independent_figures(design, tolerances, seed, idx):
    """Each sample's sensor figures computed on its own: its modes, then its own reduction."""
    dev = sample_device_deviations(seed, idx, tolerances)
    drive_hz = solve_modal_batch(design, dev)["drive_hz"]
    return [sensor_figures(design, deviations_from_arrays(dev, j),
                           omega_ref=2.0 * np.pi * drive_hz[j]) for j in range(len(idx))]


def test_study_figures_equal_an_independent_per_device_computation(paper_design):
    rows = run_batch(paper_design, ALL_FIELDS, "sensor", 9, 3, 9)["columns"]
    own = _independent_figures(paper_design, ALL_FIELDS, 9, range(3, 9))
    assert list(rows["status"]) == ["ok"] * 6
    for j, figures in enumerate(own):
        for name in SENSOR_FIGURES:
            assert rows[name][j] == figures[name], (j, name)
    # trimmed parts: the rate_2 axis near its calibrated unit scale factor
    assert rows["scale_factor_2"] == pytest.approx(np.ones(6), abs=0.1)


def test_without_batch_models_each_device_is_reduced_on_its_own(paper_design, monkeypatch):
    """The batch's reduction failing costs time, not results: each device's own reduction."""
    def fail(self, omega_ref, idx):
        raise np.linalg.LinAlgError("singular")

    monkeypatch.setattr(montecarlo._Batch, "reduced_models", fail)
    dev = sample_device_deviations(1, range(2), Tolerances())
    assert list(solve_modal_batch(paper_design, dev, reduced_models=True)["model"]) == [None] * 2
    rows = run_batch(paper_design, Tolerances(), "sensor", 1, 0, 2)["columns"]
    own = _independent_figures(paper_design, Tolerances(), 1, range(2))
    for j, figures in enumerate(own):
        for name in SENSOR_FIGURES:
            assert rows[name][j] == figures[name], (j, name)
