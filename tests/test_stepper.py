"""The exact ZOH stepper: rate expansion about anchors equals the direct matrix exponential."""

from __future__ import annotations

import numpy as np
import pytest

from reduced_order import preset, symmetric_modal_model
from reduced_order.models.stepper import ExactStepper

MODEL = symmetric_modal_model(preset("paper"))
SCALE = np.r_[np.ones(3), np.full(3, 1e-5), np.full(3, 1e7)]  # rad, rad/s / omega, torque


@pytest.mark.parametrize("h", [1e-7, 2e-6, 1.7e-5, 1e-4, 1e-3])
def test_expansion_equals_direct_expm_within_reach(h):
    st = ExactStepper(MODEL)
    rng = np.random.default_rng(7)
    anchor = (0.0, 3.0, -2.0)
    st.step(np.zeros(8), h, anchor, np.zeros(5))  # sets the anchor
    worst = 0.0
    for _ in range(40):
        rates = tuple(np.array(anchor) + rng.uniform(-1, 1, 3) * st._reach / h / 3)
        buf = np.r_[rng.standard_normal(6) / SCALE[:6], rng.standard_normal(2) * [1e-9, 1e-4],
                    rng.standard_normal(3) * 1e-9, rng.standard_normal(2) * 1e-7, rates]
        ref = st.exact_matrix(h, rates) @ buf[:13]
        st.advance(buf, h)
        worst = max(worst, np.max(np.abs(buf[:6] - ref[:6]) * SCALE[:6])
                    / np.max(np.abs(ref[:6]) * SCALE[:6]))
    assert st.anchor_count == 1  # every step used the expansion
    # the reference expm itself rounds at ~1e-13 times the norm omega h of its argument
    omega = 2 * np.pi * MODEL.natural_frequencies_hz[1]
    assert worst < 2e-13 * max(1.0, omega * h)


def test_new_anchor_beyond_reach_and_cache_per_step_size():
    st = ExactStepper(MODEL)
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
    from reduced_order.models.reductors import imperfect_modal_model
    from reduced_order.physics.imperfect_device import ImperfectDevice
    from reduced_order.physics.imperfect_tethers import TetherDeviation

    d = preset("paper")
    devs = (TetherDeviation(width=-0.01 * d.tether_width), TetherDeviation(angle=0.005),
            TetherDeviation(skew=2e-4), TetherDeviation())
    st = ExactStepper(imperfect_modal_model(ImperfectDevice(d, devs)))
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
