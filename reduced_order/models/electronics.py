"""Digital drive and sense electronics of the gyroscope, sampled at the communication step.

Pure numpy/scipy (and the signal declarations; no pythonfmu): this module is vendored into
``DriveElectronics.fmu`` and ``SenseElectronics.fmu`` and also runs directly in the pure-Python
closed loop. Each class keeps its whole internal state in one flat float array ``state`` and its
outputs in ``outputs`` (so an FMU can expose and save them), and advances with
``step(h, *inputs)`` over one communication step of length ``h`` [s].

Phase convention (as :mod:`reduced_order.models.baseband`): the NCO phase is ``phi``; the drive is
locked when ``theta_1 = a sin(phi)``, so the drive velocity ``a w cos(phi)`` is in phase with the
*in-phase* reference ``ref_cos = cos(phi)``; ``ref_sin = sin(phi)`` is the quadrature reference.
Synchronous demodulation of a signal ``y`` gives ``y_I = LPF[2 y cos(phi)]`` and
``y_Q = LPF[2 y sin(phi)]`` (so ``y = y_I cos(phi) + y_Q sin(phi)`` for a slowly varying
envelope); the Coriolis torques ``g W2 theta_1_dot`` on theta_3 and ``-g W3 theta_1_dot`` on
theta_2 are in the I channel.

Timing (one Jacobi co-simulation step, the master exchanges values at the communication points
``t_k``): at ``t_k`` an electronics unit receives the plant outputs sampled at ``t_k`` and the
drive references at ``t_k``; it forms the demodulation products at ``t_k``, feeds them, held over
the step, to exactly discretised low-pass filters (zero-order hold, :func:`scipy.linalg.expm`,
cached per step size) and updates its loop filters; the outputs it returns are those at
``t_{k+1}``, which the plant then holds over ``[t_{k+1}, t_{k+2}]``. The held (staircase) carrier
torque is compensated: its phase is advanced by ``w h / 2`` and its amplitude divided by
``sinc(w h / 2)``, so the fundamental of the staircase is exactly the intended
``u cos(phi(t))``. What remains is an envelope delay of about one step, included in the loop
designs of :mod:`reduced_order.analysis.loops`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from ..signals import DRIVE_ELECTRONICS, SENSE_ELECTRONICS, names

__all__ = [
    "butterworth_ss", "ZohFilter", "DriveElectronics", "SenseElectronics",
    "DRIVE_OUTPUTS", "SENSE_OUTPUTS",
]

TWO_PI = 2.0 * math.pi


def butterworth_ss(order: int, cutoff_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Analog Butterworth low-pass of unit DC gain as a well-scaled cascade state space.

    The filter is a cascade of second-order sections ``w^2 / (s^2 + 2 zeta w s + w^2)`` (plus a
    first-order section ``w / (s + w)`` for odd orders), each with the states ``(y, y'/w)``, so
    that every matrix entry is of order ``w = 2 pi cutoff_hz`` (no companion-form
    coefficients ``w^n``).

    Parameters
    ----------
    order : int
        Filter order, 1 to 8.
    cutoff_hz : float
        -3 dB frequency [Hz].

    Returns
    -------
    A : ndarray (order, order), B : ndarray (order,), C : ndarray (order,)
        ``x' = A x + B u``, ``y = C x``.
    """
    n = int(order)
    if n != order or not 1 <= n <= 8:
        raise ValueError(f"filter order must be an integer in 1..8, got {order!r}")
    if not (math.isfinite(cutoff_hz) and cutoff_hz > 0.0):
        raise ValueError(f"cutoff must be a finite frequency > 0 Hz, got {cutoff_hz!r}")
    w = TWO_PI * float(cutoff_hz)
    A = np.zeros((n, n))
    B = np.zeros(n)
    C = np.zeros(n)
    src = None  # index of the state that is the previous section's output (None: the input)
    i = 0
    if n % 2:
        A[0, 0] = -w
        B[0] = w
        src, i = 0, 1
    for k in range(n // 2):
        zeta = math.sin(math.pi * (2 * k + 1) / (2 * n))  # poles at -zeta w +- j w sqrt(1-zeta^2)
        a, b = i, i + 1
        A[a, b] = w                       # y' = w v
        A[b, a] = -w                      # v' = w (u - y - 2 zeta v)
        A[b, b] = -2.0 * zeta * w
        if src is None:
            B[b] = w
        else:
            A[b, src] += w
        src, i = a, i + 2
    C[src] = 1.0
    return A, B, C


class ZohFilter:
    """A SISO continuous filter applied to several channels, discretised exactly per step size.

    ``x_{k+1} = Phi x_k + Gamma u_k`` for the input ``u_k`` held over the step (zero-order hold);
    ``y_{k+1} = C x_{k+1}``. The discretisation
    ``[[Phi, Gamma], [0, 1]] = expm([[A, B], [0, 0]] h)`` is cached for the last few step sizes.

    Parameters
    ----------
    A, B, C : ndarray
        Continuous filter (n x n, n, n).
    cache_size : int
        Number of step sizes kept.
    """

    def __init__(self, A: np.ndarray, B: np.ndarray, C: np.ndarray, cache_size: int = 8) -> None:
        self.A = np.asarray(A, dtype=float)
        self.B = np.asarray(B, dtype=float)
        self.C = np.asarray(C, dtype=float)
        self.order = self.A.shape[0]
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._cache_size = cache_size

    def matrices(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """``(Phi^T, Gamma)`` for one step, transposed for row-stacked channel states.

        Parameters
        ----------
        h : float
            Step size [s].

        Returns
        -------
        PhiT : ndarray, shape (n, n)
            Transposed state-transition matrix ``Phi^T``.
        Gamma : ndarray, shape (n,)
            Response of the state to the held unit input.
        """
        hit = self._cache.get(h)
        if hit is None:
            n = self.order
            aug = np.zeros((n + 1, n + 1))
            aug[:n, :n] = self.A * h
            aug[:n, n] = self.B * h
            E = expm(aug)
            hit = (np.ascontiguousarray(E[:n, :n].T), E[:n, n].copy())
            if len(self._cache) >= self._cache_size:
                self._cache.clear()
            self._cache[h] = hit
        return hit


def _sinc_half(wh: float) -> float:
    """``sin(wh/2) / (wh/2)``: amplitude of the fundamental of a zero-order-held sinusoid."""
    x = 0.5 * wh
    return 1.0 if abs(x) < 1e-8 else math.sin(x) / x


# --------------------------------------------------------------------------- drive
DRIVE_OUTPUTS = names(DRIVE_ELECTRONICS.outputs)


class _Parametrised:
    """Construction from and export to a parameter dict (keys: the class's ``PARAMETERS``)."""

    PARAMETERS: tuple[str, ...] = ()

    @classmethod
    def from_parameters(cls, params: dict):
        """Build from a dict with the keys of :attr:`PARAMETERS` (extra keys ignored)."""
        return cls(**{k: params[k] for k in cls.PARAMETERS if k in params})

    def parameters(self) -> dict:
        """The parameters as a dict (SI)."""
        return {k: getattr(self, k) for k in self.PARAMETERS}


class DriveElectronics(_Parametrised):
    """Drive loop: PLL (phase detector, PI loop filter, NCO) and AGC (PI on the amplitude).

    Per step, with ``theta_1(t_k)``:

    1. demodulation with the NCO references: ``I = LPF[2 theta_1 cos phi]``,
       ``Q = LPF[2 theta_1 sin phi]`` (Butterworth, order ``lpf_order``, cut-off ``lpf_cutoff``);
       locked, ``I = a sin(e)``, ``Q = a cos(e)`` for ``theta_1 = a sin(phi + e)``;
    2. phase detector ``e = atan2(I, Q)`` [rad], amplitude ``A = hypot(I, Q)`` [rad];
    3. PLL loop filter ``w_nco = 2 pi f_center + pll_kp e + pll_ki * int(e)``, the integral and
       the total correction clamped to ``+- 2 pi pll_range``; NCO ``phi += w_nco h``;
    4. AGC ``u = agc_kp (amplitude_setpoint - A) + agc_ki * int(...)``, clamped to
       ``+- torque_limit`` with conditional integration (anti-windup);
    5. drive torque ``torque_1 = u cos(phi)``, in phase with the drive velocity when locked
       (ZOH-compensated, see the module docstring).

    Parameters
    ----------
    f_center : float
        NCO free-running frequency [Hz].
    amplitude_setpoint : float
        Drive amplitude setpoint [rad].
    pll_kp : float
        PLL proportional gain [rad/s per rad = 1/s].
    pll_ki : float
        PLL integral gain [rad/s^2 per rad = 1/s^2].
    pll_range : float, optional
        Largest frequency correction [Hz] (default: 5 % of ``f_center``).
    agc_kp : float
        AGC proportional gain [N m/rad].
    agc_ki : float
        AGC integral gain [N m/(rad s)].
    torque_limit : float
        Largest drive torque amplitude [N m].
    lpf_cutoff : float
        Demodulator low-pass cut-off [Hz].
    lpf_order : int
        Demodulator low-pass (Butterworth) order, 1 to 8.

    Attributes
    ----------
    state : ndarray
        ``[phi, pll_integrator, agc_integrator, lpf_I (n), lpf_Q (n)]``.
    outputs : ndarray
        Values of :data:`DRIVE_OUTPUTS` at the current time.
    """

    INTERFACE = DRIVE_ELECTRONICS
    PARAMETERS = names(INTERFACE.parameters)
    INTEGER_PARAMETERS = ("lpf_order",)

    def __init__(self, f_center: float, amplitude_setpoint: float, pll_kp: float, pll_ki: float,
                 agc_kp: float, agc_ki: float, torque_limit: float, lpf_cutoff: float,
                 lpf_order: int = 4, pll_range: float | None = None) -> None:
        self.f_center = float(f_center)
        self.amplitude_setpoint = float(amplitude_setpoint)
        self.pll_kp = float(pll_kp)
        self.pll_ki = float(pll_ki)
        self.pll_range = 0.05 * self.f_center if pll_range is None else float(pll_range)
        self.agc_kp = float(agc_kp)
        self.agc_ki = float(agc_ki)
        self.torque_limit = float(torque_limit)
        self.lpf_cutoff = float(lpf_cutoff)
        self.lpf_order = int(lpf_order)
        self.validate()
        self.filter = ZohFilter(*butterworth_ss(self.lpf_order, self.lpf_cutoff))
        n = self.filter.order
        self.state = np.zeros(3 + 2 * n)
        self.outputs = np.zeros(len(DRIVE_OUTPUTS))
        self._lpf = self.state[3:].reshape(2, n)  # view: rows I, Q
        self.reset()

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first bad parameter."""
        for name in ("f_center", "amplitude_setpoint", "torque_limit", "lpf_cutoff", "pll_range"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"parameter '{name}' must be a finite number > 0 (got {v!r})")
        for name in ("pll_kp", "pll_ki", "agc_kp", "agc_ki"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"parameter '{name}' must be a finite number >= 0 (got {v!r})")
        if not 1 <= self.lpf_order <= 8:
            raise ValueError("parameter 'lpf_order' must be an integer in 1..8 "
                             f"(got {self.lpf_order!r})")

    def reset(self) -> None:
        """Initial state: NCO at phase 0 and ``f_center``, integrators and filters empty."""
        self.state[:] = 0.0
        self._set_outputs(0.0, TWO_PI * self.f_center, 0.0, 0.0, self._agc(0.0, 0.0, commit=False),
                          h=None)

    def _agc(self, amplitude: float, h: float, commit: bool = True) -> float:
        err = self.amplitude_setpoint - amplitude
        eta = self.state[2]
        eta_new = eta + self.agc_ki * err * h
        u = self.agc_kp * err + eta_new
        lim = self.torque_limit
        if u > lim or u < -lim:  # saturated: do not integrate further into the limit
            if (u > lim and err > 0.0) or (u < -lim and err < 0.0):
                eta_new = eta
            u = min(max(self.agc_kp * err + eta_new, -lim), lim)
        if commit:
            self.state[2] = eta_new
        return u

    def _set_outputs(self, phi: float, w: float, e: float, amplitude: float, u: float,
                     h: float | None) -> None:
        y = self.outputs
        if h is None:  # before the first step: no ZOH compensation known yet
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

    def step(self, h: float, theta_1: float) -> np.ndarray:
        """Advance over one communication step.

        Parameters
        ----------
        h : float
            Step size [s].
        theta_1 : float
            Drive pickoff angle at the start of the step [rad].

        Returns
        -------
        ndarray
            :attr:`outputs` at the end of the step (the same array, updated in place).
        """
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
        # NCO: integrate the frequency of this step, then update the loop filter
        phi = (phi + w * h) % TWO_PI
        x[0] = phi
        wr = TWO_PI * self.pll_range
        xi = min(max(x[1] + self.pll_ki * e * h, -wr), wr)
        x[1] = xi
        w_new = TWO_PI * self.f_center + min(max(self.pll_kp * e + xi, -wr), wr)
        u = self._agc(amp, h)
        self._set_outputs(phi, w_new, e, amp, u, h)
        return self.outputs


# --------------------------------------------------------------------------- sense
SENSE_OUTPUTS = names(SENSE_ELECTRONICS.outputs)


class SenseElectronics(_Parametrised):
    """Sense chain: synchronous demodulation, low-pass, calibrated rates, optional force rebalance.

    Per step, with ``theta_2, theta_3, ref_cos, ref_sin`` at ``t_k`` and the NCO frequency
    ``f_est``:

    1. demodulated tilt channels ``theta_j_I = LPF[2 theta_j cos phi]`` (Coriolis, in phase with
       the drive velocity) and ``theta_j_Q = LPF[2 theta_j sin phi]`` (quadrature), j = 2, 3;
    2. open loop (``force_rebalance = 0``): ``rate_2_est = theta_3_I / scale_factor``,
       ``rate_3_est = -theta_2_I / scale_factor`` (the Coriolis torque is ``+g W2 theta_1_dot``
       on theta_3 and ``-g W3 theta_1_dot`` on theta_2); quadrature estimates likewise from the
       Q channels;
    3. force rebalance (``force_rebalance = 1``): PI controllers null all four channels,
       ``u_jc = -(fr_kp theta_jc + fr_ki int theta_jc)``, and feed
       ``torque_j = u_jI cos phi + u_jQ sin phi`` back (ZOH-compensated); the rates then follow
       from the rebalance torques: ``rate_2_est = -u_3I / rebalance_scale_factor``,
       ``rate_3_est = u_2I / rebalance_scale_factor`` with ``rebalance_scale_factor = g a w``.

    Parameters
    ----------
    scale_factor : float
        In-phase mechanical scale factor ``Re S`` [rad per rad/s = s].
    rebalance_scale_factor : float
        Coriolis torque amplitude per unit rate ``g a w`` [N m s/rad].
    force_rebalance : int
        0 open loop (default), 1 force rebalance.
    fr_kp : float
        Rebalance proportional gain [N m/rad].
    fr_ki : float
        Rebalance integral gain [N m/(rad s)].
    torque_limit : float
        Largest rebalance torque amplitude per channel [N m].
    lpf_cutoff : float
        Demodulator low-pass cut-off [Hz].
    lpf_order : int
        Demodulator low-pass (Butterworth) order, 1 to 8.

    Attributes
    ----------
    state : ndarray
        ``[lpf (4 channels x n, row-major: theta_2_I, theta_2_Q, theta_3_I, theta_3_Q),
        integrators (4)]``.
    outputs : ndarray
        Values of :data:`SENSE_OUTPUTS` at the current time.
    """

    INTERFACE = SENSE_ELECTRONICS
    PARAMETERS = names(INTERFACE.parameters)
    INTEGER_PARAMETERS = ("lpf_order", "force_rebalance")

    def __init__(self, scale_factor: float, rebalance_scale_factor: float, lpf_cutoff: float,
                 lpf_order: int = 4, force_rebalance: int = 0, fr_kp: float = 0.0,
                 fr_ki: float = 0.0, torque_limit: float = 1e-9) -> None:
        self.scale_factor = float(scale_factor)
        self.rebalance_scale_factor = float(rebalance_scale_factor)
        self.force_rebalance = int(force_rebalance)
        self.fr_kp = float(fr_kp)
        self.fr_ki = float(fr_ki)
        self.torque_limit = float(torque_limit)
        self.lpf_cutoff = float(lpf_cutoff)
        self.lpf_order = int(lpf_order)
        self.validate()
        self.filter = ZohFilter(*butterworth_ss(self.lpf_order, self.lpf_cutoff))
        n = self.filter.order
        self.state = np.zeros(4 * n + 4)
        self.outputs = np.zeros(len(SENSE_OUTPUTS))
        self._lpf = self.state[:4 * n].reshape(4, n)
        self._int = self.state[4 * n:]
        self._p = np.zeros(4)
        self._sign = np.array([1.0, 1.0, -1.0, -1.0])  # rate_3 from u_2, rate_2 from -u_3
        self.reset()

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first bad parameter."""
        for name in ("scale_factor", "rebalance_scale_factor", "torque_limit", "lpf_cutoff"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"parameter '{name}' must be a finite number > 0 (got {v!r})")
        for name in ("fr_kp", "fr_ki"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"parameter '{name}' must be a finite number >= 0 (got {v!r})")
        if self.force_rebalance not in (0, 1):
            raise ValueError("parameter 'force_rebalance' must be 0 or 1 "
                             f"(got {self.force_rebalance!r})")
        if not 1 <= self.lpf_order <= 8:
            raise ValueError("parameter 'lpf_order' must be an integer in 1..8 "
                             f"(got {self.lpf_order!r})")

    def reset(self) -> None:
        """Empty filters and integrators; all outputs zero."""
        self.state[:] = 0.0
        self.outputs[:] = 0.0

    def step(self, h: float, theta_2: float, theta_3: float, ref_cos: float, ref_sin: float,
             f_est: float) -> np.ndarray:
        """Advance over one communication step.

        Parameters
        ----------
        h : float
            Step size [s].
        theta_2, theta_3 : float
            Tilt pickoff angles at the start of the step [rad].
        ref_cos, ref_sin : float
            Drive references ``cos phi``, ``sin phi`` at the start of the step [1].
        f_est : float
            NCO frequency over the step [Hz] (for the rebalance-torque timing).

        Returns
        -------
        ndarray
            :attr:`outputs` at the end of the step (the same array, updated in place).
        """
        p = self._p
        p[0] = 2.0 * theta_2 * ref_cos
        p[1] = 2.0 * theta_2 * ref_sin
        p[2] = 2.0 * theta_3 * ref_cos
        p[3] = 2.0 * theta_3 * ref_sin
        phiT, gam = self.filter.matrices(h)
        lpf = self._lpf
        lpf[...] = lpf @ phiT
        lpf += p[:, None] * gam
        ch = lpf @ self.filter.C  # theta_2_I, theta_2_Q, theta_3_I, theta_3_Q at t_{k+1}
        y = self.outputs
        y[6:10] = ch
        if self.force_rebalance:
            integ = self._int
            lim = self.torque_limit
            new = integ + (self.fr_ki * h) * ch
            u = -(self.fr_kp * ch + new)
            over = np.abs(u) > lim
            if over.any():  # conditional integration (anti-windup), then clamp
                grow = over & (np.sign(u) == -np.sign(ch))
                new[grow] = integ[grow]
                u = np.clip(-(self.fr_kp * ch + new), -lim, lim)
            integ[:] = new
            w = TWO_PI * f_est
            # references at the middle of the step the torque will be held over: t_{k+1} + h/2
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

