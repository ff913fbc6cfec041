"""``run_demo(design=...)`` / ``gyro-fmu demo --preset --set``: the demo on any design.

* the paper preset given explicitly gives the default demo's numbers, bit for bit;
* another design reaches MemsGyro.fmu, the electronics FMUs and GyroSensor.fmu: the drive
  frequency the demo reports is that of :func:`reduced_order.physics.modes.modal_analysis` of
  the design (not the paper's), the PLL locks to it, the electronics designed for it meet the
  criteria, and the python backend runs the same design.
"""

from __future__ import annotations

import pytest

from reduced_order import preset
from reduced_order.physics.modes import modal_analysis
from system_examples.demo import CRITERIA, run_demo
from system_examples.experiment import Experiment, design_model, paper_design

#: the shortened experiment of tests/test_closed_loop.py
SHORT = Experiment(t_first=0.010, t_second=0.035, t_end=0.060, settle_s=0.010,
                   lock_window_s=0.0025)
#: a design whose drive mode is 7 % above the paper's
WIDE = {"tether_width": 2.2e-6}
_TIMING = ("wall", "speed", "us_per_step", "runtime", "files")


def _numbers(result) -> dict:
    """The demo's JSON without wall times and file names."""

    def strip(x):
        if isinstance(x, dict):
            return {k: strip(v) for k, v in x.items() if not any(t in k for t in _TIMING)}
        if isinstance(x, list):
            return [strip(v) for v in x]
        return x

    return strip(result.to_dict())


def test_paper_design_explicit_is_the_default_bit_for_bit(tmp_path):
    assert design_model(preset("paper")) is paper_design()  # one cache entry
    kw = dict(backend="python", experiment=SHORT, modes=("open_loop",), progress=False,
              plots=False)
    default = run_demo(tmp_path / "default", **kw)
    explicit = run_demo(tmp_path / "explicit", design=preset("paper"), **kw)
    a, b = _numbers(default), _numbers(explicit)
    assert a["preset"] == b["preset"] == "paper" and a["overrides"] == b["overrides"] == {}
    assert a == b
    assert "imperfect" in a and a["passed"]
    assert ((tmp_path / "default" / "closed_loop_imperfect.csv").read_bytes()
            == (tmp_path / "explicit" / "closed_loop_imperfect.csv").read_bytes())
    assert ((tmp_path / "default" / "closed_loop_open_loop.csv").read_bytes()
            == (tmp_path / "explicit" / "closed_loop_open_loop.csv").read_bytes())


@pytest.mark.slow
def test_modified_design_reaches_the_fmus(tmp_path, fmu_dir):
    """tether_width 2.2 um: MemsGyro.fmu's drive resonance and the PLL's lock move to the
    design's drive frequency; the electronics designed for it pass; python backend agrees."""
    design = preset("paper").replace(**WIDE)
    f_design = modal_analysis(design).first("drive").frequency_hz
    f_paper = modal_analysis(preset("paper")).first("drive").frequency_hz
    assert f_design / f_paper - 1.0 > 0.05  # a different device
    kw = dict(experiment=SHORT, modes=("open_loop",), progress=False, plots=False,
              perturbations=(), design=design, preset_name="paper", overrides=WIDE)
    res = run_demo(tmp_path / "fmu", backend="fmu", fmu_dir=fmu_dir, **kw).to_dict()
    assert res["preset"] == "paper" and res["overrides"] == WIDE
    assert res["f_drive_hz"] == pytest.approx(f_design, rel=1e-9)
    assert res["drive_frequency_hz"] == pytest.approx(f_design, rel=CRITERIA["pll_lock"][1])
    # the electronics the FMUs ran are the ones designed for this device
    model, loops = design_model(design, SHORT.steps_per_period)
    used = res["runs"]["open_loop"]["parameters"]
    sense = loops.sense_parameters(False)
    for k in ("scale_factor", "rebalance_scale_factor", "fr_kp", "fr_ki"):
        assert used["sense"][k] == pytest.approx(sense[k], rel=1e-15), k
    for k, v in loops.drive_parameters().items():
        if k != "f_center":
            assert used["drive"][k] == pytest.approx(v, rel=1e-15), k
    assert res["scale_factor_predicted"]["open_loop"]["rate_2"] == pytest.approx(1.0, rel=1e-3)
    failed = {k: v for k, v in res["checks"].items() if not v["passed"]}
    assert not failed, failed
    assert {k.split(".")[0] for k in res["checks"]} >= {"sensor_rate_error", "sensor_arw"}
    # the python backend runs the same device and electronics
    py = run_demo(tmp_path / "py", backend="python", **kw).to_dict()
    assert py["f_drive_hz"] == pytest.approx(res["f_drive_hz"], rel=1e-12)
    for ax in ("rate_2", "rate_3"):
        assert py["scale_factor_measured"]["open_loop"][ax] == pytest.approx(
            res["scale_factor_measured"]["open_loop"][ax], rel=1e-9)
    assert py["settling_time_s"] == pytest.approx(res["settling_time_s"], rel=1e-9)


def test_design_without_its_source_is_recorded_against_paper(tmp_path):
    """Q_drive 2000: run_demo without preset_name records preset paper with the changed field;
    the python backend runs the AGC designed for the lower Q (half the integral gain and torque
    limit of the paper's), which holds the amplitude and settles as predicted."""
    design = preset("paper").replace(Q_drive=2000.0)
    res = run_demo(tmp_path, backend="python", experiment=SHORT, modes=("open_loop",),
                   progress=False, plots=False, perturbations=(), design=design).to_dict()
    assert res["preset"] == "paper" and res["overrides"] == {"Q_drive": 2000.0}
    used = res["runs"]["open_loop"]["parameters"]["drive"]
    paper = paper_design(SHORT.steps_per_period)[1].drive_parameters()
    for k in ("agc_ki", "torque_limit"):
        assert used[k] == design_model(design, SHORT.steps_per_period)[1].drive_parameters()[k]
        assert used[k] == pytest.approx(0.5 * paper[k], rel=1e-3), k
    assert res["settling_time_s"] == pytest.approx(res["settling_time_predicted_s"],
                                                   rel=CRITERIA["settling_time"][1])
    assert res["passed"]
