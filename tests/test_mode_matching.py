"""Mode matching: electrostatic tilt tuning, its scale factor and bandwidth,
the bias loop, the errors and ``gyro-fmu modematch``.

Measured on the paper device (default electrodes, Q = 1000; see docs/physics_beyond_linear.md):

* the electrostatic stiffness is exactly quadratic in V; the coupled six-dof tilt eigenvalue is
  affine in V^2 to 1.8e-8 and its slope is k_e / M_T to 1.8e-8; the closed-form bias puts the
  coupled tilt at the target to 4.1e-9 (relative), the drive does not move (<1e-9);
* the scale factor equals the closed form g a w_D / (M_T (w_T^2 - w_D^2 + j w_D C_T / M_T)) to
  ~1e-14, grows as 1/split (log-log slope -1.010 from 800 to 100 Hz) and saturates at g a / C_T
  at match (x 200.8); the aligned bandwidth (gain within +-3 dB of DC) equals the exact transfer
  function's to ~1e-12, the two-pole form to < 1 % for splits <= 800 Hz (1.7 % at the untuned
  1550 Hz); it is 0.543 x split at 200 Hz (sqrt(1 - 10^(-3/20)) = 0.540: the +3 dB point on
  the rise to the split peak) and sigma / 2 pi = f_T0 / (2 Q) at match (8.106 Hz against 8.125 Hz);
* bias loop at 10 Hz: crossover 0.796 Hz, phase margin 60.5 deg, gain margin 25.1 dB
  (= 1 / (K_i T |G0|)); from zero bias within 0.1 Hz after 1.83 s, a -1e-3 tilt-stiffness step
  (-8.98 Hz) rejected to 0.1 Hz in 0.86 s, final error 5e-6 Hz, the linear sampled-loop
  prediction of the drift response within 2.3e-4 of the step.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from strict_json import loads as strict_json

from reduced_order.analysis import mode_matching as mm
from reduced_order.constants import DRIVE_AMPLITUDE
from reduced_order.physics.electrostatics import Electrodes, electrostatic_stiffness
from system_examples import cli

SPLITS = (800.0, 400.0, 200.0, 100.0, 50.0, 20.0, 10.0, 1.0, 0.0)


@pytest.fixture(scope="module")
def table(paper_design):
    return {p.target_split_hz: p for p in mm.mode_matching_table(paper_design, SPLITS)}


@pytest.fixture(scope="module")
def tuning(paper_design):
    return mm.tilt_tuning(paper_design)


@pytest.fixture(scope="module")
def loop(paper_design):
    return mm.design_bias_loop(paper_design, 10.0)


@pytest.fixture(scope="module")
def run(loop):
    return mm.simulate_bias_loop(loop, duration=6.0, drift=-1e-3, drift_time=3.0,
                                 tolerance_hz=0.1)


# ------------------------------------------------------------------------------ the tuning
def test_electrostatic_stiffness_is_quadratic_in_the_bias(paper_design):
    K1 = electrostatic_stiffness(Electrodes(bias=1.0), paper_design)["K4"]
    K = electrostatic_stiffness(Electrodes(bias=2.7), paper_design)["K4"]
    np.testing.assert_allclose(np.diag(K), 2.7**2 * np.diag(K1), rtol=1e-13, atol=0.0)
    # off-diagonals: zero for the symmetric quadrants, up to the rounding of the sector sums
    scale = np.sqrt(np.abs(np.outer(np.diag(K), np.diag(K))))
    off = ~np.eye(4, dtype=bool)
    assert np.all(np.abs(K[off]) <= 1e-12 * scale[off] + 1e-300)
    assert K1[0, 0] == 0.0 and K1[1, 1] < 0.0  # the drive is untouched, the tilt softened


def test_coupled_tilt_eigenvalue_is_affine_in_v2(paper_design, tuning):
    w2 = []
    for u in (0.0, 5.0, 10.0):
        f = mm.coupled_frequencies_hz(paper_design, math.sqrt(u))
        w2.append((2 * math.pi * 0.5 * (f["tilt_low"] + f["tilt_high"])) ** 2)
    curvature = (w2[2] - 2 * w2[1] + w2[0]) / (w2[2] - w2[0])
    slope = (w2[2] - w2[0]) / 10.0 * tuning.tilt_mass / tuning.tilt_softening_per_v2
    assert abs(curvature) < 1e-7  # measured 1.8e-8
    assert slope == pytest.approx(1.0, rel=1e-7)  # measured 1.8e-8


def test_two_frequency_routes_agree(paper_design, table, tuning):
    for s, p in table.items():
        target = tuning.split_hz if s is None else s
        assert p.split_hz == pytest.approx(target, abs=1e-6)
        assert abs(p.route_difference) < 1e-8  # measured 4.1e-9 (6e-5 Hz)
        assert p.coupled_drive_hz == pytest.approx(tuning.drive_hz, rel=1e-9)
    # the reduced model's other frequencies: drive unchanged, bounce softened
    sol = mm.bias_for_split(paper_design, 0.0)
    f = mm.tuned_modal_model(paper_design, sol.bias).natural_frequencies_hz
    assert f[0] == pytest.approx(tuning.drive_hz, rel=1e-15) and f[1] == pytest.approx(f[0])
    fc = mm.coupled_frequencies_hz(paper_design, sol.bias)
    assert fc["bounce"] == pytest.approx(f[3], rel=1e-6)


def test_bias_is_the_closed_form(paper_design, tuning):
    sol = mm.bias_for_split(paper_design, 100.0)
    w = 2 * math.pi * (tuning.drive_hz + 100.0)
    assert tuning.tilt_stiffness + sol.bias**2 * tuning.tilt_softening_per_v2 == \
        pytest.approx(tuning.tilt_mass * w * w, rel=1e-12)
    assert sol.pull_in_margin == pytest.approx(sol.bias / tuning.pull_in_voltage)
    assert mm.bias_for_split(paper_design, tuning.split_hz).bias == 0.0


# ------------------------------------------------------------------------------ responses
def test_scale_factor_against_the_closed_form(paper_design, table, tuning):
    nominal = mm.tuned_modal_model(paper_design, 0.0)
    g, C = nominal.g, nominal.damping[2]
    wD = 2 * math.pi * tuning.drive_hz
    Q0 = math.sqrt(nominal.stiffness[2] * nominal.mass[2]) / C
    wT0 = 2 * math.pi * tuning.tilt_hz
    for p in table.values():
        wT = 2 * math.pi * p.tilt_hz
        Q = Q0 * wT / wT0  # the damping coefficient is kept: Q follows w_T
        assert p.tilt_quality_factor == pytest.approx(Q, rel=1e-9)
        S = g * DRIVE_AMPLITUDE * wD / (tuning.tilt_mass * abs(wT**2 - wD**2 + 1j * wD * wT / Q))
        assert p.scale_factor == pytest.approx(S, rel=1e-9)
        assert p.scale_factor_closed_form == pytest.approx(S, rel=1e-9)
    assert table[0.0].scale_factor == pytest.approx(g * DRIVE_AMPLITUDE / C, rel=1e-9)
    assert table[0.0].scale_factor_phase_deg == pytest.approx(-90.0, abs=1e-6)
    assert math.isnan(table[0.0].bandwidth_in_phase_hz)  # theta_3_I vanishes at match


def test_scale_factor_grows_as_one_over_split(table, tuning):
    # splits much larger than the half-power half-width sigma / 2 pi = 8.1 Hz
    big = [s for s in table if s is not None and s >= 100.0]
    for s in big:
        p = table[s]
        expected = (tuning.split_hz / s) * (tuning.tilt_hz + tuning.drive_hz) \
            / (p.tilt_hz + tuning.drive_hz)
        assert p.scale_factor_gain == pytest.approx(expected, rel=0.01)
    slope = math.log(table[100.0].scale_factor / table[800.0].scale_factor) / math.log(100 / 800)
    assert slope == pytest.approx(-1.0, abs=0.02)  # measured -1.010
    # near match the gain saturates: damping-limited
    assert table[1.0].scale_factor_gain == pytest.approx(table[0.0].scale_factor_gain, rel=0.01)


def test_bandwidth_against_the_closed_forms(paper_design, table):
    for s, p in table.items():
        assert p.bandwidth_closed_form_hz == pytest.approx(p.bandwidth_hz, rel=1e-6)
        if s is not None:  # two-pole form: the sum-frequency poles dropped
            assert p.bandwidth_two_pole_hz == pytest.approx(p.bandwidth_hz, rel=0.01)
        if s is not None and s > 0.0:  # the in-phase channel, responses.sense_bandwidth_hz
            model = mm.tuned_modal_model(paper_design, p.bias)
            assert mm.bandwidth_closed_form_hz(model, aligned=False) == \
                pytest.approx(p.bandwidth_in_phase_hz, rel=1e-6)
            sigma_hz = model.damping[2] / (2 * model.mass[2]) / (2 * math.pi)
            assert mm.two_pole_bandwidth_hz(p.split_hz, sigma_hz, aligned=False) == \
                pytest.approx(p.bandwidth_in_phase_hz, rel=0.01)
    assert abs(table[None].bandwidth_two_pole_hz / table[None].bandwidth_hz - 1) < 0.02  # 1.7 %
    # far from match the gain stays within 3 dB up to sqrt(1 - 10^(-3/20)) x split, on the rise
    # to the split peak; the -3 dB point beyond the peak is sqrt(1 + 10^(3/20)) x split
    assert table[200.0].bandwidth_hz == pytest.approx(math.sqrt(1 - 10 ** (-3 / 20)) * 200,
                                                      rel=0.01)
    assert table[200.0].minus_3db_hz == pytest.approx(math.sqrt(1 + 10 ** (3 / 20)) * 200,
                                                      rel=0.01)
    # below a split of about 2.2 sigma (18 Hz) the peak is under 3 dB: the band ends at -3 dB
    assert table[10.0].bandwidth_hz == pytest.approx(table[10.0].minus_3db_hz, rel=1e-9)
    assert table[10.0].bandwidth_hz > table[20.0].bandwidth_hz
    # at match sigma = f_T0 / (2 Q)
    model = mm.tuned_modal_model(paper_design, 0.0)
    sigma_hz = model.damping[2] / (2 * model.mass[2]) / (2 * math.pi)
    assert sigma_hz == pytest.approx(model.natural_frequencies_hz[2] / (2 * 1000.0), rel=1e-9)
    assert table[0.0].bandwidth_hz == pytest.approx(sigma_hz, rel=0.01)  # measured -0.24 %


# ------------------------------------------------------------------------------ bias loop
def test_bias_loop_margins(loop):
    a = math.exp(-loop.sample_period / loop.estimator_time_constant)
    k = loop.integral_gain * loop.sample_period * abs(loop.plant_gain_hz_per_v2) * (1 - a)

    def L(w: float) -> complex:
        z = np.exp(1j * w * loop.sample_period)
        return k / ((z - 1) * (z - a))

    wc = 2 * math.pi * loop.crossover_hz
    assert abs(L(wc)) == pytest.approx(1.0, rel=1e-6)
    assert 180 + math.degrees(np.angle(L(wc))) == pytest.approx(loop.phase_margin_deg, abs=1e-3)
    assert loop.gain_margin == pytest.approx(loop.gain_margin_closed_form, rel=1e-6)
    wpc = math.acos((1 + a) / 2) / loop.sample_period
    assert loop.phase_crossover_hz == pytest.approx(wpc / (2 * math.pi), rel=1e-6)
    assert abs(L(wpc)) == pytest.approx(1 / loop.gain_margin, rel=1e-6)
    # measured: PM 60.5 deg, GM 25.1 dB, crossover 0.796 Hz (design 0.5 / tau = 0.796 Hz)
    assert loop.phase_margin_deg > 55.0 and loop.gain_margin_db > 20.0
    assert loop.crossover_hz == pytest.approx(loop.design_crossover_hz, rel=0.01)


def test_bias_loop_converges_and_rejects_drift(loop, run):
    assert run.settling_time < 2.5  # measured 1.83 s from zero bias (1550 Hz) to 10 +- 0.1 Hz
    assert run.drift_open_loop_hz == pytest.approx(-8.98, abs=0.01)  # the step it must reject
    assert run.drift_settling_time < 1.2  # measured 0.86 s
    assert abs(run.final_error_hz) < 1e-3  # measured 5e-6 Hz
    assert run.linear_drift_difference < 1e-3  # measured 2.3e-4
    final_u = loop.plant.u_for_split(loop.target_split_hz, run.drift)
    assert run.bias[-1] ** 2 == pytest.approx(final_u, rel=1e-5)


def test_bias_loop_stays_clear_of_pull_in(paper_design, loop, run, tuning):
    assert not run.saturated
    assert run.peak_bias < 0.6 * tuning.pull_in_voltage  # measured 3.36 V against 6.34 V
    assert loop.u_max == pytest.approx((0.9 * tuning.pull_in_voltage) ** 2)


# ------------------------------------------------------------------------------ errors
def test_unreachable_targets(paper_design, tuning):
    with pytest.raises(ValueError, match="above the untuned split"):
        mm.bias_for_split(paper_design, tuning.split_hz + 1.0)
    with pytest.raises(ValueError, match="negative: the tilt would fall below the drive"):
        mm.bias_for_split(paper_design, -1.0)
    with pytest.raises(ValueError, match="finite"):
        mm.bias_for_split(paper_design, math.nan)
    narrow = paper_design.replace(tether_width=1.0e-6)  # split 6320 Hz, pull-in 4.37 V
    with pytest.raises(ValueError, match=r"pull-in voltage .* margin V/V_pi = 1\.06"):
        mm.bias_for_split(narrow, 0.0)
    assert mm.bias_for_split(narrow, 3000.0).pull_in_margin < 1.0
    wide = paper_design.replace(tether_width=2.4e-6)  # tilt below drive untuned
    with pytest.raises(ValueError, match="already lies below the drive"):
        mm.bias_for_split(wide, 0.0)


# ------------------------------------------------------------------------------ the command
def test_cli_json_is_strict(capsys):
    assert cli.main(["modematch", "--json", "--split-hz", "100,0"]) == 0
    data = strict_json(capsys.readouterr().out)
    rows = data["table"]
    assert [r["target_split_hz"] for r in rows] == [None, 100.0, 0.0]
    assert rows[0]["bias"] == 0.0 and rows[0]["scale_factor_gain"] == 1.0
    assert rows[2]["bandwidth_in_phase_hz"] is None and rows[2]["bandwidth_in_phase_hz_note"]
    assert data["bias_loop"]["phase_margin_deg"] > 55.0
    assert data["drive_amplitude_rad"] == DRIVE_AMPLITUDE


def test_cli_table_and_plot(capsys, tmp_path):
    assert cli.main(["modematch", "--split-hz", "50", "--plot", str(tmp_path / "p")]) == 0
    out = capsys.readouterr()
    assert "untuned" in out.out and "phase margin" in out.out
    assert (tmp_path / "p" / mm.MODE_MATCHING_PNG).stat().st_size > 10_000


@pytest.mark.parametrize("argv, needle", [
    (["--split-hz", "100,abc"], "not a decimal number"),
    (["--split-hz", "5000"], "above the untuned split"),
    (["--split-hz", "-5"], "--split-hz must be >= 0"),
    (["--drift", "0.5"], "must be <= 0.05"),
    (["--plot", "/dev/null"], "is not a folder"),
])
def test_cli_bad_input_one_line(capsys, argv, needle):
    assert cli.main(["modematch", *argv]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("gyro-fmu: error: ") and needle in lines[0]
