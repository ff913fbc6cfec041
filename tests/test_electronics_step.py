"""The fused-matrix steps of the drive and sense electronics agree with the straightforward
numpy implementation they replaced (kept here as the reference), and keep the FMU contract:
``state`` one flat array updated in place, ``outputs`` written in place (also when replaced by
another array), everything that affects the future in ``state`` and ``outputs``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reduced_order.models.electronics import (
    DRIVE_OUTPUTS,
    SENSE_OUTPUTS,
    DriveElectronics,
    SenseElectronics,
    ZohFilter,
    butterworth_ss,
)

TWO_PI = 2.0 * math.pi
N_STEPS = 20000
F0 = 14700.0
H = 1.0 / F0 / 32.0
# the paper design at this step size (AGC integral gain x 10: its limits are reached in 20000 steps)
DRIVE = dict(f_center=F0, amplitude_setpoint=0.01, pll_kp=1848.9057210835917,
             pll_ki=697021.035664362, pll_range=735.0, agc_kp=6.000674098363833e-09,
             agc_ki=2.771196028600172e-06, torque_limit=2.9403303079420363e-10, lpf_cutoff=2500.0,
             lpf_order=4)
SENSE = dict(scale_factor=9.752412774310145e-07, rebalance_scale_factor=3.1834557321394165e-14,
             fr_kp=0.0, fr_ki=8.19963443238138e-06, torque_limit=4.775183598209125e-13,
             lpf_cutoff=250.0, lpf_order=4)


# ------------------------------------------------------------------- reference implementation
def _sinc_half(wh: float) -> float:
    x = 0.5 * wh
    return 1.0 if abs(x) < 1e-8 else math.sin(x) / x


class _RefDrive:
    """The drive step as implemented before the fused matrix (numpy on the channel arrays)."""

    def __init__(self, p: dict) -> None:
        self.f_center = float(p["f_center"])
        self.amplitude_setpoint = float(p["amplitude_setpoint"])
        self.pll_kp = float(p["pll_kp"])
        self.pll_ki = float(p["pll_ki"])
        self.pll_range = float(p["pll_range"])
        self.agc_kp = float(p["agc_kp"])
        self.agc_ki = float(p["agc_ki"])
        self.torque_limit = float(p["torque_limit"])
        self.filter = ZohFilter(*butterworth_ss(int(p["lpf_order"]), float(p["lpf_cutoff"])))
        n = self.filter.order
        self.state = np.zeros(3 + 2 * n)
        self.outputs = np.zeros(len(DRIVE_OUTPUTS))
        self._lpf = self.state[3:].reshape(2, n)
        self.clamped = 0
        self.state[:] = 0.0
        self._set_outputs(0.0, TWO_PI * self.f_center, 0.0, 0.0, self._agc(0.0, 0.0, commit=False),
                          h=None)

    def _agc(self, amplitude, h, commit=True):
        err = self.amplitude_setpoint - amplitude
        eta = self.state[2]
        eta_new = eta + self.agc_ki * err * h
        u = self.agc_kp * err + eta_new
        lim = self.torque_limit
        if u > lim or u < -lim:
            if (u > lim and err > 0.0) or (u < -lim and err < 0.0):
                eta_new = eta
            u = min(max(self.agc_kp * err + eta_new, -lim), lim)
        if commit:
            self.state[2] = eta_new
        return u

    def _set_outputs(self, phi, w, e, amplitude, u, h):
        y = self.outputs
        if h is None:
            lead, gain = 0.0, 1.0
        else:
            lead, gain = 0.5 * w * h, 1.0 / _sinc_half(w * h)
        y[0] = gain * u * math.cos(phi + lead)
        y[1] = math.cos(phi)
        y[2] = math.sin(phi)
        y[3] = w / TWO_PI
        y[4] = amplitude
        y[5] = e
        y[6] = u

    def step(self, h, theta_1):
        x = self.state
        phi = x[0]
        w = TWO_PI * self.outputs[3]
        two = 2.0 * theta_1
        phiT, gam = self.filter.matrices(h)
        lpf = self._lpf
        lpf[...] = lpf @ phiT
        lpf[0] += (two * math.cos(phi)) * gam
        lpf[1] += (two * math.sin(phi)) * gam
        C = self.filter.C
        i_ch = float(lpf[0] @ C)
        q_ch = float(lpf[1] @ C)
        e = math.atan2(i_ch, q_ch)
        amp = math.hypot(i_ch, q_ch)
        phi = (phi + w * h) % TWO_PI
        x[0] = phi
        wr = TWO_PI * self.pll_range
        self.clamped += abs(x[1] + self.pll_ki * e * h) > wr
        xi = min(max(x[1] + self.pll_ki * e * h, -wr), wr)
        x[1] = xi
        w_new = TWO_PI * self.f_center + min(max(self.pll_kp * e + xi, -wr), wr)
        u = self._agc(amp, h)
        self._set_outputs(phi, w_new, e, amp, u, h)
        return self.outputs


class _RefSense:
    """The sense step as implemented before the fused matrix (numpy on the channel arrays)."""

    def __init__(self, p: dict) -> None:
        self.scale_factor = float(p["scale_factor"])
        self.rebalance_scale_factor = float(p["rebalance_scale_factor"])
        self.force_rebalance = int(p["force_rebalance"])
        self.fr_kp = float(p["fr_kp"])
        self.fr_ki = float(p["fr_ki"])
        self.torque_limit = float(p["torque_limit"])
        self.filter = ZohFilter(*butterworth_ss(int(p["lpf_order"]), float(p["lpf_cutoff"])))
        n = self.filter.order
        self.state = np.zeros(4 * n + 4)
        self.outputs = np.zeros(len(SENSE_OUTPUTS))
        self._lpf = self.state[:4 * n].reshape(4, n)
        self._int = self.state[4 * n:]
        self._p = np.zeros(4)
        self.saturated = self.held = 0

    def step(self, h, theta_2, theta_3, ref_cos, ref_sin, f_est):
        p = self._p
        p[0] = 2.0 * theta_2 * ref_cos
        p[1] = 2.0 * theta_2 * ref_sin
        p[2] = 2.0 * theta_3 * ref_cos
        p[3] = 2.0 * theta_3 * ref_sin
        phiT, gam = self.filter.matrices(h)
        lpf = self._lpf
        lpf[...] = lpf @ phiT
        lpf += p[:, None] * gam
        ch = lpf @ self.filter.C
        y = self.outputs
        y[6:10] = ch
        if self.force_rebalance:
            integ = self._int
            lim = self.torque_limit
            new = integ + (self.fr_ki * h) * ch
            u = -(self.fr_kp * ch + new)
            over = np.abs(u) > lim
            if over.any():
                self.saturated += 1
                grow = over & (np.sign(u) == -np.sign(ch))
                self.held += grow.any()
                new[grow] = integ[grow]
                u = np.clip(-(self.fr_kp * ch + new), -lim, lim)
            integ[:] = new
            w = TWO_PI * f_est
            psi = 1.5 * w * h
            cp, sp = math.cos(psi), math.sin(psi)
            c = ref_cos * cp - ref_sin * sp
            s = ref_sin * cp + ref_cos * sp
            g = 1.0 / _sinc_half(w * h)
            y[4] = g * (u[0] * c + u[1] * s)
            y[5] = g * (u[2] * c + u[3] * s)
            k = 1.0 / self.rebalance_scale_factor
            y[0] = -u[2] * k
            y[1] = u[0] * k
            y[2] = -u[3] * k
            y[3] = u[1] * k
        else:
            k = 1.0 / self.scale_factor
            y[0] = ch[2] * k
            y[1] = -ch[0] * k
            y[2] = ch[3] * k
            y[3] = -ch[1] * k
            y[4] = y[5] = 0.0
        return y


# ------------------------------------------------------------------------------ inputs
def _steps(n: int = N_STEPS, change_step: bool = False) -> np.ndarray:
    """Step sizes: ``H``, or ``H`` with a stretch of another step size in the middle."""
    h = np.full(n, H)
    if change_step:
        h[n // 3: n // 2] = 0.75 * H
    return h


def _drive_input(h: np.ndarray) -> np.ndarray:
    """theta_1 far off the NCO frequency (PLL at its clamps), then near it; small at first (AGC
    at its positive limit), then ringing up far past the setpoint (AGC unwinding to the negative
    limit); with pickoff noise."""
    rng = np.random.default_rng(1)
    t = np.concatenate([[0.0], np.cumsum(h)[:-1]])
    f = np.where(t < 0.3 * t[-1], F0 + 900.0, F0 + 60.0)
    phase = np.concatenate([[0.4], 0.4 + np.cumsum(TWO_PI * f * h)[:-1]])
    t_up = 0.4 * t[-1]
    amp = np.where(t < t_up, 0.003, 0.03 - 0.027 * np.exp(-(t - t_up) / 0.002))
    return amp * np.sin(phase) + 1e-5 * rng.standard_normal(t.size)


def _sense_inputs(h: np.ndarray, size: float) -> tuple[np.ndarray, ...]:
    """theta_2, theta_3 with Coriolis and quadrature parts that change size and sign, and NCO
    references and frequency that wander a little."""
    rng = np.random.default_rng(2)
    n = h.size
    f = F0 + 3.0 * np.sin(np.arange(n) * 1e-3)
    phi = np.concatenate([[0.1], 0.1 + np.cumsum(TWO_PI * f * h)[:-1]])
    level = np.repeat([1.0, -1.0, 0.02, -0.3, 0.5], -(-n // 5))[:n]
    a2, q2 = size * level, -0.4 * size * level[::-1]
    a3, q3 = -0.7 * size * level, 0.2 * size
    noise = 1e-3 * size
    theta_2 = a2 * np.cos(phi) + q2 * np.sin(phi) + noise * rng.standard_normal(n)
    theta_3 = a3 * np.cos(phi) + q3 * np.sin(phi) + noise * rng.standard_normal(n)
    return theta_2, theta_3, np.cos(phi), np.sin(phi), f


def _run(unit, h: np.ndarray, inputs: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
    rows = [a.tolist() for a in inputs]
    ys, xs = [], []
    for k, hk in enumerate(h.tolist()):
        ys.append(unit.step(hk, *(r[k] for r in rows)).copy())
        xs.append(unit.state.copy())
    return np.array(ys), np.array(xs)


def _assert_agree(new: np.ndarray, ref: np.ndarray, what: str) -> None:
    """Every column agrees to 1e-12 of its peak."""
    peak = np.max(np.abs(ref), axis=0)
    dev = np.max(np.abs(new - ref), axis=0)
    bad = dev > 1e-12 * peak
    assert not bad.any(), f"{what}: columns {np.flatnonzero(bad)}: {dev[bad]} vs peak {peak[bad]}"


# ------------------------------------------------------------------------------ tests
@pytest.mark.parametrize("order, change_step", [(4, False), (3, True), (1, False)])
def test_drive_step_agrees_with_reference(order, change_step):
    p = dict(DRIVE, lpf_order=order)
    new, ref = DriveElectronics.from_parameters(p), _RefDrive(p)
    np.testing.assert_array_equal(new.outputs, ref.outputs)
    h = _steps(change_step=change_step)
    theta_1 = _drive_input(h)
    y_ref, x_ref = _run(ref, h, (theta_1,))
    y_new, x_new = _run(new, h, (theta_1,))
    lim = p["torque_limit"]
    assert (y_ref[:, 6] == lim).sum() > 100 and (y_ref[:, 6] == -lim).sum() > 100  # AGC limits
    assert ref.clamped > 100  # PLL clamps
    assert abs(y_ref[-1, 5]) < 0.1 and abs(y_ref[-1, 4] - 0.03) < 3e-3  # locked at the end
    _assert_agree(y_new, y_ref, "outputs")
    _assert_agree(x_new, x_ref, "state")


@pytest.mark.parametrize("fr, kp, order, change_step, size", [
    (1, 0.0, 4, False, 2e-5),    # the design: integral only, saturates and unwinds
    (1, 3e-8, 2, True, 2e-5),    # with a proportional part
    (1, 0.0, 4, False, 1e-8),    # linear range only
    (0, 0.0, 4, False, 2e-5),
    (0, 0.0, 5, True, 1e-7),
])
def test_sense_step_agrees_with_reference(fr, kp, order, change_step, size):
    p = dict(SENSE, force_rebalance=fr, fr_kp=kp, lpf_order=order)
    new, ref = SenseElectronics.from_parameters(p), _RefSense(p)
    h = _steps(change_step=change_step)
    inputs = _sense_inputs(h, size)
    y_ref, x_ref = _run(ref, h, inputs)
    y_new, x_new = _run(new, h, inputs)
    if fr and size > 1e-6:
        assert ref.held > 100 and ref.saturated < N_STEPS - 100  # anti-windup exercised
    elif fr:
        assert ref.saturated == 0
    _assert_agree(y_new, y_ref, "outputs")
    _assert_agree(x_new, x_ref, "state")


@pytest.mark.parametrize("cls, params, inputs", [
    (DriveElectronics, DRIVE, lambda h: (_drive_input(h),)),
    (SenseElectronics, dict(SENSE, force_rebalance=1), lambda h: _sense_inputs(h, 2e-5)),
])
def test_fmu_contract_state_and_outputs_in_place(cls, params, inputs):
    unit = cls.from_parameters(params)
    slots = np.zeros(len(unit.outputs) + 2)
    view = slots[1:-1]
    view[...] = unit.outputs
    unit.outputs = view  # as the FMU does: the outputs are its value table
    state = unit.state
    assert state.ndim == 1 and state.dtype == float
    h = _steps(3000)
    u = [np.asarray(a) for a in inputs(h)]  # numpy scalars, as the FMU passes them
    for k in range(1000):
        assert unit.step(H, *(a[k] for a in u)) is view
    saved_x, saved_y = state.copy(), view.copy()
    first = [unit.step(H, *(a[k] for a in u)).copy() for k in range(1000, 3000)]
    assert unit.state is state
    state[...] = saved_x  # restore in place, as the FMU does
    view[...] = saved_y
    again = [unit.step(H, *(a[k] for a in u)).copy() for k in range(1000, 3000)]
    np.testing.assert_array_equal(again, first)
    assert slots[0] == 0.0 and slots[-1] == 0.0
    # a fresh unit fed the saved state continues identically
    other = cls.from_parameters(params)
    other.state[...] = saved_x
    other.outputs[...] = saved_y
    np.testing.assert_array_equal([other.step(H, *(a[k] for a in u)).copy()
                                   for k in range(1000, 3000)], first)
    unit.reset()
    np.testing.assert_array_equal(unit.outputs, cls.from_parameters(params).outputs)
    assert not unit.state.any()
