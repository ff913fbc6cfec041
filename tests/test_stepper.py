"""The exact ZOH stepper: rate expansion about grid anchors and the eigen path equal the direct
matrix exponential; a step's result depends only on the buffer, h and the decision state."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.linalg import expm, matrix_balance

from reduced_order import preset, symmetric_modal_model
from reduced_order.models.stepper import ExactStepper

MODEL = symmetric_modal_model(preset("paper"))
SCALE = np.r_[np.ones(3), np.full(3, 1e-5), np.full(3, 1e7)]  # rad, rad/s / omega, torque
STATE_SCALE = np.r_[np.ones(3), np.full(3, 1e-5), 1e9, 1e4]  # all 8 states, buffer order
H_DRIVE = 1.0 / MODEL.natural_frequencies_hz[0] / 32  # [s]


def _imperfect_model():
    from reduced_order.models.reductors import imperfect_modal_model
    from reduced_order.physics.imperfect_device import ImperfectDevice
    from reduced_order.physics.imperfect_tethers import TetherDeviation

    d = preset("paper")
    devs = (TetherDeviation(width=-0.01 * d.tether_width), TetherDeviation(angle=0.005),
            TetherDeviation(skew=2e-4), TetherDeviation())
    return imperfect_modal_model(ImperfectDevice(d, devs))


def _random_buffer(rng, rates) -> np.ndarray:
    return np.r_[rng.standard_normal(6) / SCALE[:6], rng.standard_normal(2) * [1e-9, 1e-4],
                 rng.standard_normal(3) * 1e-9, rng.standard_normal(2) * 1e-7, rates]


def _balanced_reference(st: ExactStepper, h: float, rates) -> np.ndarray:
    """expm of the generator after an exact power-of-two balancing (the plain expm of the
    unbalanced generator rounds at 1e-13 omega h; this one at ~1e-15 omega h)."""
    G, (s, _) = matrix_balance(h * st._generator(rates), permute=False, separate=True)
    return (expm(G) * s[:, None] / s[None, :])[:8]


def _scaled_error(x: np.ndarray, ref: np.ndarray) -> float:
    return float(np.max(np.abs(x - ref) * STATE_SCALE) / np.max(np.abs(ref) * STATE_SCALE))


@pytest.mark.parametrize("h", [1e-7, 2e-6, 1.7e-5, 1e-4, 1e-3])
def test_expansion_equals_direct_expm_within_reach(h):
    st = ExactStepper(MODEL, anchor_after=1)  # Dyson anchors from the first step
    rng = np.random.default_rng(7)
    spacing = st.rate_grid(h)
    anchor = spacing * np.round(np.array([0.0, 3.0, -2.0]) / spacing)  # a grid point
    worst = 0.0
    for _ in range(40):
        rates = tuple(anchor + rng.uniform(-0.5, 0.5, 3) * spacing)  # its cell
        buf = _random_buffer(rng, rates)
        ref = st.exact_matrix(h, rates) @ buf[:13]
        st.advance(buf, h)
        worst = max(worst, np.max(np.abs(buf[:6] - ref[:6]) * SCALE[:6])
                    / np.max(np.abs(ref[:6]) * SCALE[:6]))
    assert st.anchor_count == 1  # every step used the expansion about one anchor
    assert st.eigen_count == 0
    # the reference expm itself rounds at ~1e-13 times the norm omega h of its argument
    omega = 2 * np.pi * MODEL.natural_frequencies_hz[1]
    assert worst < 2e-13 * max(1.0, omega * h)


def test_new_anchor_beyond_reach_and_cache_per_step_size():
    st = ExactStepper(MODEL, anchor_after=1)
    x, u = np.r_[1e-3, np.zeros(7)], np.zeros(5)
    st.step(x, 2e-6, (0.0, 0.0, 0.0), u)
    st.step(x, 2e-6, (0.0, 0.0, 0.0), u)
    assert st.anchor_count == 1
    st.step(x, 2e-6, (0.0, 0.0, 1e3), u)  # far away: exact expm at a new anchor
    assert st.anchor_count == 2
    st.step(x, 4e-6, (0.0, 0.0, 1e3), u)  # another step size
    assert st.anchor_count == 3


def test_pack_unpack_round_trip():
    x = np.arange(8.0)
    buf = ExactStepper.pack(x, np.arange(5.0) + 10, (20.0, 21.0, 22.0))
    np.testing.assert_array_equal(ExactStepper.unpack(buf), x)
    np.testing.assert_array_equal(buf[13:], [20.0, 21.0, 22.0])


def test_imperfect_device_is_stepped_as_one_coupled_block():
    st = ExactStepper(_imperfect_model(), anchor_after=1)
    assert len(st._blocks) == 1  # bounce couples to drive and tilt
    rng = np.random.default_rng(11)
    h = 4e-6
    buf = np.r_[1e-3, np.zeros(15)]
    st.advance(buf, h)
    for _ in range(30):
        buf[13:16] = [0.0, 2.0, -1.0] + rng.uniform(-0.5, 0.5, 3)
        ref = st.exact_matrix(h, tuple(buf[13:16])) @ buf[:13]
        st.advance(buf, h)
        np.testing.assert_allclose(buf[:8], ref, rtol=1e-9, atol=1e-13 * np.max(np.abs(ref)))
    assert st.anchor_count == 1


@pytest.mark.parametrize("imperfect", [False, True])
@pytest.mark.parametrize("h", [1e-7, 1e-6, 2e-6, 1.7e-5, 1e-4, 1e-3])
def test_eigen_path_equals_direct_expm(h, imperfect):
    st = ExactStepper(_imperfect_model() if imperfect else MODEL, anchor_after=10**9)
    rng = np.random.default_rng(3)
    omega = 2 * np.pi * MODEL.natural_frequencies_hz[3]
    worst = worst_plain = spread = 0.0
    for rates in [(0.0, 0.0, 0.0), (50.0, -50.0, 50.0), (0.0, 0.0, -50.0)] + [
            tuple(rng.uniform(-50, 50, 3)) for _ in range(12)]:
        buf = _random_buffer(rng, rates)
        z = buf[:13].copy()
        st.advance(buf, h)
        ref, plain = _balanced_reference(st, h, rates) @ z, st.exact_matrix(h, rates) @ z
        worst = max(worst, _scaled_error(buf[:8], ref))
        worst_plain = max(worst_plain, _scaled_error(buf[:8], plain))
        spread = max(spread, _scaled_error(plain, ref))
    assert st.anchor_count == 0 and st.eigen_count > 0  # every step took the eigen path
    # within 1e-12 of the balanced expm, or within the two references' own disagreement (the
    # imperfect device at h = 1e-3, omega h = 160: both expm round at a few 1e-12 there)
    assert worst < max(1e-12, 2 * spread)
    if not imperfect:  # the plain expm's own rounding (for the coupled block at h = 1e-3 the
        # plain expm is off by ~1e-10 in the bounce rows, the balanced one agrees with us)
        assert worst_plain < 2e-13 * max(1.0, omega * h)


def _pattern_run(st: ExactStepper, buf: np.ndarray, steps: np.ndarray, rates: np.ndarray,
                 start: int = 0, stop: int | None = None) -> list[np.ndarray]:
    out = []
    for k in range(start, len(steps) if stop is None else stop):
        buf[13:16] = rates[k]
        st.advance(buf, steps[k])
        out.append(buf.copy())
    return out


def _mixed_schedule(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Step sizes: random, then fixed runs of two sizes, then random again; rates: a sine on
    one axis changing every 2nd step, a ramp on another, every 3rd step."""
    rng = np.random.default_rng(seed)
    steps = H_DRIVE * rng.uniform(0.5, 1.5, n)
    steps[n // 4: n // 2] = H_DRIVE
    steps[n // 2: 5 * n // 8] = 0.7 * H_DRIVE
    k = np.arange(n)
    rates = np.zeros((n, 3))
    rates[:, 1] = 20 * np.sin(2 * np.pi * (k // 2) / 300)
    rates[:, 2] = -15 + 30 * (k // 3) / (n // 3)
    return steps, rates


def test_restore_into_fresh_stepper_is_bit_exact():
    steps, rates = _mixed_schedule(1200, seed=5)
    st = ExactStepper(MODEL)
    buf = np.r_[1e-3, np.zeros(5), 1e-9, 0.0, np.zeros(8)]
    run = _pattern_run(st, buf, steps, rates)
    assert st.anchor_count > 0 and st.eigen_count > 0  # both paths were taken
    for mid in (100, 310, 330, 620, 700, 900):  # random, fixed runs, switching, random
        st2 = ExactStepper(MODEL)
        st3 = ExactStepper(MODEL)
        # the state at step mid: replay to there and save buffer and decision state
        b = np.r_[1e-3, np.zeros(5), 1e-9, 0.0, np.zeros(8)]
        _pattern_run(st3, b, steps, rates, stop=mid)
        saved = json.loads(json.dumps(st3.decision_state()))
        np.testing.assert_array_equal(b, run[mid - 1])
        st2.restore_decision_state(saved)
        rest = _pattern_run(st2, b, steps, rates, start=mid)
        assert all(np.array_equal(a, c) for a, c in zip(rest, run[mid:], strict=True)), mid


def test_run_agrees_with_stepwise_expm():
    n = 2000
    rng = np.random.default_rng(9)
    steps = H_DRIVE * rng.uniform(0.5, 1.5, n)
    steps[n // 2:] = H_DRIVE  # the second half at one step size: Dyson anchors
    k = np.arange(n)
    rates = np.c_[rng.uniform(-20, 20, n), 10 * np.sin(k / 50), np.zeros(n)]
    rates[1::2] = rates[0::2]  # rates change every 2nd step
    st = ExactStepper(MODEL)
    buf = np.r_[1e-3, 0.0, 0.0, 0.0, 1e-3 * 9e4, 0.0, 1e-9, 0.0, 1e-9, 0.0, 0.0, 1e-7, 0.0,
                np.zeros(3)]
    ref = buf[:13].copy()
    worst = 0.0
    for j in range(n):
        buf[13:16] = rates[j]
        st.advance(buf, steps[j])
        ref[:8] = st.exact_matrix(steps[j], tuple(rates[j])) @ ref
        worst = max(worst, _scaled_error(buf[:8], ref[:8]))
    assert st.anchor_count > 0 and st.eigen_count > 0
    assert worst < 1e-10


def test_few_anchors_for_a_sine_at_fixed_step():
    st = ExactStepper(MODEL)
    buf = np.r_[1e-3, np.zeros(15)]
    for k in range(5000):
        buf[14] = 20 * np.sin(2 * np.pi * k / 1000)
        buf[15] = 5 * np.cos(2 * np.pi * k / 700)
        st.advance(buf, H_DRIVE)
    assert 1 <= st.anchor_count <= 10
    assert st.eigen_count <= st._anchor_after  # eigen path only until the step was anchored
    assert st.decision_state()["anchored_steps"] == [H_DRIVE]


def test_decision_rule_and_state_validation():
    st = ExactStepper(MODEL, anchor_after=3, max_anchored_steps=2)
    buf = np.r_[1e-3, np.zeros(15)]
    for h in (1e-6, 1e-6):
        st.advance(buf, h)
    assert st.decision_state() == {"anchored_steps": [], "run_step": 1e-6, "run_count": 2}
    st.advance(buf, 1e-6)  # third consecutive step: anchored
    assert st.decision_state()["anchored_steps"] == [1e-6] and st.anchor_count == 1
    for h in (2e-6,) * 3 + (3e-6,) * 3:
        st.advance(buf, h)
    state = st.decision_state()
    assert state == {"anchored_steps": [2e-6, 3e-6], "run_step": 3e-6, "run_count": 3}
    before = buf.copy()
    st.advance(buf, 0.0)  # no step, no decision
    np.testing.assert_array_equal(buf, before)
    assert st.decision_state() == state
    for bad in (None, [], {"anchored_steps": []},
                {**state, "extra": 1},
                {**state, "anchored_steps": [1e-6, 2e-6, 3e-6]},  # too many
                {**state, "anchored_steps": [1e-6, 1e-6]},
                {**state, "anchored_steps": [float("nan")]},
                {**state, "anchored_steps": [0.0]},
                {**state, "anchored_steps": ["1e-6"]},
                {**state, "run_step": float("inf")},
                {**state, "run_count": 4},
                {**state, "run_count": -1},
                {**state, "run_count": 1.5},
                {**state, "run_count": True}):
        with pytest.raises(ValueError):
            st.restore_decision_state(bad)
        assert st.decision_state() == state  # unchanged
    st.restore_decision_state({"anchored_steps": [], "run_step": 0.0, "run_count": 0})
    assert st.decision_state() == {"anchored_steps": [], "run_step": 0.0, "run_count": 0}


def test_non_finite_rates_give_non_finite_states():
    st = ExactStepper(MODEL, anchor_after=1)
    for path_h in (2e-6, 3e-6):
        buf = np.r_[1e-3, np.zeros(12), 0.0, np.nan, 0.0]
        st.advance(buf, path_h)
        assert not np.all(np.isfinite(buf[:8]))
    st = ExactStepper(MODEL)
    buf = np.r_[1e-3, np.zeros(12), np.inf, 0.0, 0.0]
    st.advance(buf, 2e-6)
    assert not np.all(np.isfinite(buf[:8]))
