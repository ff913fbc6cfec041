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

Implementation (a step costs a few microseconds of Python; it runs once per communication step):
the linear part of a step, every channel's filter ``x' = Phi x + Gamma p`` and its output
``C x'``, is one matrix-vector product ``[state', y] = M [state, p]`` with a matrix built once
per step size (:func:`_fused_step_matrix`); ``state`` is the head of that work vector, so it stays
one flat array that is updated in place (an FMU saves it and restores into it). The nonlinear
rest (phase detector, PI loops with clamps and anti-windup, NCO, references and outputs) is plain
float arithmetic; ``outputs`` is written in place and the previous NCO frequency is read back from
it, so an FMU may replace it by a view of its own value table.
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


def _zoh_gain(half: float) -> float:
    """Gain ``1 / sinc(w h / 2)`` that restores the fundamental of a zero-order-held sinusoid.

    Parameters
    ----------
    half : float
        Half the phase advance per step, ``w h / 2`` [rad].

    Returns
    -------
    float
        ``(w h / 2) / sin(w h / 2)`` below the Nyquist limit (``w h < pi``); 1 beyond it, where
        a held sinusoid has no fundamental to restore (so a huge step cannot make the torque
        exceed about pi/2 times its limit).
    """
    if abs(half) < 1e-8:
        return 1.0
    if abs(half) >= 0.5 * math.pi:
        return 1.0
    return half / math.sin(half)


def _fused_step_matrix(filt: ZohFilter, h: float, n_state: int, first: int,
                       n_channels: int) -> np.ndarray:
    """The linear part of one electronics step as one square matrix.

    The matrix acts on the work vector ``z = [state, p]`` (the unit's whole flat state, then the
    held filter inputs ``p`` of the ``n_channels`` channels) and returns
    ``[state', y]``: the state with every channel's filter advanced over the step,
    ``x' = Phi x + Gamma p``, the other state entries passed through unchanged (identity
    rows), and the channel outputs ``y = C x' = (C Phi) x + (C Gamma) p``.

    Parameters
    ----------
    filt : ZohFilter
        The channel filter (order ``n``).
    h : float
        Step size [s].
    n_state : int
        Length of the state vector.
    first : int
        Index of the first filter state; channel ``c`` has the states
        ``first + c n ... first + (c + 1) n - 1``.
    n_channels : int
        Number of filtered channels.

    Returns
    -------
    ndarray, shape (n_state + n_channels, n_state + n_channels)
        The step matrix.
    """
    phiT, gam = filt.matrices(h)
    phi = phiT.T
    n = filt.order
    c_phi = filt.C @ phi
    c_gam = float(filt.C @ gam)
    size = n_state + n_channels
    M = np.zeros((size, size))
    M[:n_state, :n_state] = np.eye(n_state)
    for c in range(n_channels):
        a, j = first + c * n, n_state + c
        M[a:a + n, a:a + n] = phi
        M[a:a + n, j] = gam
        M[j, a:a + n] = c_phi
        M[j, j] = c_gam
    return M


def _anti_windup(integ: float, new: float, ch: float, u: float, kp: float,
                 lim: float) -> tuple[float, float]:
    """One rebalance channel when some channel is past the limit.

    Parameters
    ----------
    integ, new : float
        Integrator before and after this step's integration.
    ch : float
        Channel value (the rebalance error).
    u : float
        Unclamped command ``-(kp ch + new)``.
    kp : float
        Proportional gain.
    lim : float
        Command limit.

    Returns
    -------
    new, u : float
        The integrator kept at ``integ`` if ``u`` is past the limit and integration would drive
        it further out (conditional integration), and the recomputed command, clamped.
    """
    if u > lim or u < -lim:
        if (u > 0.0 and ch < 0.0) or (u < 0.0 and ch > 0.0):
            new = integ
        u = min(max(-(kp * ch + new), -lim), lim)
    return new, u


# --------------------------------------------------------------------------- drive
DRIVE_OUTPUTS = names(DRIVE_ELECTRONICS.outputs)


class _Parametrised:
    """Construction from and export to a parameter dict (keys: the class's ``PARAMETERS``), and
    the check of each parameter against its declared range (``INTERFACE.parameters``)."""

    INTERFACE = None
    PARAMETERS: tuple[str, ...] = ()

    @classmethod
    def from_parameters(cls, params: dict):
        """Build from a dict with the keys of :attr:`PARAMETERS` (extra keys ignored)."""
        return cls(**{k: params[k] for k in cls.PARAMETERS if k in params})

    def parameters(self) -> dict:
        """The parameters as a dict (SI)."""
        return {k: getattr(self, k) for k in self.PARAMETERS}

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first parameter outside its declared range, and the
        range."""
        for s in self.INTERFACE.parameters:
            s.check(getattr(self, s.name))


class _FusedLinearPart:
    """Work vector and per-step-size matrix of the fused linear part of a step.

    The state is a view of the head of the work vector ``_z = [state, p]``; one step writes the
    filter inputs ``p`` into its tail, forms ``_w = M _z`` (:func:`_fused_step_matrix`) and copies
    the new state ``_w[:state.size]`` back into ``state``.
    """

    _FILTER_OFFSET = 0  # index of the first filter state in ``state``
    _CHANNELS = 1       # number of filtered channels
    _CACHE_SIZE = 8     # step sizes kept

    def _allocate(self, n_state: int) -> None:
        size = n_state + self._CHANNELS
        self._n_state = n_state
        self._z = np.zeros(size)
        self.state = self._z[:n_state]
        self._w = np.zeros(size)
        self._w_state = self._w[:n_state]
        self._w_channels = self._w[n_state:]
        self._matrices: dict[float, np.ndarray] = {}

    def _step_matrix(self, h: float) -> np.ndarray:
        """Build (and cache) the step matrix for step size ``h``."""
        cache = self._matrices
        if len(cache) >= self._CACHE_SIZE:
            cache.clear()
        M = cache[h] = _fused_step_matrix(self.filter, h, self.state.size, self._FILTER_OFFSET,
                                          self._CHANNELS)
        return M


class DriveElectronics(_FusedLinearPart, _Parametrised):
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
    _FILTER_OFFSET, _CHANNELS = 3, 2  # filters of I and Q after phi and the integrators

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
        self._allocate(3 + 2 * self.filter.order)
        self._z_head = self._z[:3]  # phi, pll_integrator, agc_integrator
        self.outputs = np.zeros(len(DRIVE_OUTPUTS))
        self.reset()

    def reset(self) -> None:
        """Initial state: NCO at phase 0 and ``f_center``, integrators and filters empty."""
        self.state[:] = 0.0
        lim = self.torque_limit
        u = min(max(self.agc_kp * self.amplitude_setpoint, -lim), lim)  # AGC at zero amplitude
        # before the first step: no ZOH compensation known yet
        self.outputs[:] = (u, 1.0, 0.0, TWO_PI * self.f_center / TWO_PI, 0.0, 0.0, u)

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
        M = self._matrices.get(h)
        if M is None:
            M = self._step_matrix(h)
        z = self._z  # [phi, pll_integrator, agc_integrator, lpf_I, lpf_Q, p_I, p_Q]
        phi, xi, eta = self._z_head.tolist()
        y = self.outputs
        w = TWO_PI * y.item(3)
        two = 2.0 * float(theta_1)
        k = self._n_state
        z[k] = two * math.cos(phi)
        z[k + 1] = two * math.sin(phi)
        M.dot(z, self._w)
        x = self.state
        x[...] = self._w_state  # the filters advanced, phi and integrators unchanged
        i_ch, q_ch = self._w_channels.tolist()
        e = math.atan2(i_ch, q_ch)
        amp = math.hypot(i_ch, q_ch)
        # NCO: integrate the frequency of this step, then update the loop filter
        phi = (phi + w * h) % TWO_PI
        wr = TWO_PI * self.pll_range  # clamps of the integral and of the total correction
        xi += self.pll_ki * e * h
        xi = -wr if xi < -wr else wr if xi > wr else xi
        dw = self.pll_kp * e + xi
        w = TWO_PI * self.f_center + (-wr if dw < -wr else wr if dw > wr else dw)
        # AGC with conditional integration (anti-windup)
        err = self.amplitude_setpoint - amp
        kp = self.agc_kp
        eta_new = eta + self.agc_ki * err * h
        u = kp * err + eta_new
        lim = self.torque_limit
        if u > lim or u < -lim:  # saturated: do not integrate further into the limit
            if (u > lim and err > 0.0) or (u < -lim and err < 0.0):
                eta_new = eta
            u = min(max(kp * err + eta_new, -lim), lim)
        x[0] = phi
        x[1] = xi
        x[2] = eta_new
        # ZOH compensation of the held torque: phase lead w h / 2, gain 1 / sinc(w h / 2)
        lead = 0.5 * (w * h)
        gain = _zoh_gain(lead)
        y[0] = gain * u * math.cos(phi + lead)
        y[1] = math.cos(phi)
        y[2] = math.sin(phi)
        y[3] = w / TWO_PI
        y[4] = amp
        y[5] = e
        y[6] = u
        return y


# --------------------------------------------------------------------------- sense
SENSE_OUTPUTS = names(SENSE_ELECTRONICS.outputs)


class SenseElectronics(_FusedLinearPart, _Parametrised):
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
       ``rate_3_est = u_2I / rebalance_scale_factor`` with ``rebalance_scale_factor = g a w``;
    4. quadrature control (open loop, ``quadrature_control = 1``): integrators null the
       two quadrature channels with a stiffness-like torque, in phase with the drive
       displacement, ``u_jQ = -qc_ki int theta_jQ``, ``torque_j = u_jQ sin phi``
       (ZOH-compensated, clamped at ``qc_torque_limit`` with anti-windup); the rate estimates
       stay the open-loop ones.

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
    quadrature_control : int
        0 off (default), 1 quadrature control in open loop.
    qc_ki : float
        Quadrature-control integral gain [N m/(rad s)].
    qc_torque_limit : float
        Largest quadrature-control torque amplitude per axis [N m].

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
    INTEGER_PARAMETERS = ("lpf_order", "force_rebalance", "quadrature_control")
    _FILTER_OFFSET, _CHANNELS = 0, 4  # theta_2_I, theta_2_Q, theta_3_I, theta_3_Q

    def __init__(self, scale_factor: float, rebalance_scale_factor: float, lpf_cutoff: float,
                 lpf_order: int = 4, force_rebalance: int = 0, fr_kp: float = 0.0,
                 fr_ki: float = 0.0, torque_limit: float = 1e-9, quadrature_control: int = 0,
                 qc_ki: float = 0.0, qc_torque_limit: float = 1e-9) -> None:
        self.quadrature_control = int(quadrature_control)
        self.qc_ki = float(qc_ki)
        self.qc_torque_limit = float(qc_torque_limit)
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
        self._allocate(4 * n + 4)
        self._w_tail = self._w[4 * n:]  # [integrators (4, unchanged), channels (4)]
        self.outputs = np.zeros(len(SENSE_OUTPUTS))
        self.reset()

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first parameter outside its declared range, or a
        calibration of 0 (the rate estimates divide by it)."""
        super().validate()
        for name in ("scale_factor", "rebalance_scale_factor"):
            if getattr(self, name) == 0.0:
                raise ValueError(f"parameter '{name}' must not be 0: the rate estimates divide "
                                 "by it (got 0.0)")

    def reset(self) -> None:
        """Empty filters and integrators; all outputs zero."""
        self.state[:] = 0.0
        self.outputs[:] = 0.0

    @staticmethod
    def _held_references(ref_cos: float, ref_sin: float, f_est: float, h: float
                         ) -> tuple[float, float, float]:
        """``(cos, sin)`` of the drive phase at the middle of the step a torque is held over,
        ``t_{k+1} + h/2``, and the ZOH gain that restores the held torque's fundamental."""
        w = TWO_PI * float(f_est)
        psi = 1.5 * w * h
        cp, sp = math.cos(psi), math.sin(psi)
        return (ref_cos * cp - ref_sin * sp, ref_sin * cp + ref_cos * sp,
                _zoh_gain(0.5 * (w * h)))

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
        M = self._matrices.get(h)
        if M is None:
            M = self._step_matrix(h)
        two_2, two_3 = 2.0 * float(theta_2), 2.0 * float(theta_3)
        ref_cos, ref_sin = float(ref_cos), float(ref_sin)
        z = self._z  # [lpf (4 x n), integrators (4), p (4)]
        j = self._n_state
        z[j] = two_2 * ref_cos
        z[j + 1] = two_2 * ref_sin
        z[j + 2] = two_3 * ref_cos
        z[j + 3] = two_3 * ref_sin
        M.dot(z, self._w)
        self.state[...] = self._w_state  # the filters advanced, integrators unchanged
        # integrators, then theta_2_I, theta_2_Q, theta_3_I, theta_3_Q at t_{k+1}
        i0, i1, i2, i3, c0, c1, c2, c3 = self._w_tail.tolist()
        y = self.outputs
        y[6:10] = self._w_channels
        if not self.force_rebalance:
            k = 1.0 / self.scale_factor
            y[0] = c2 * k
            y[1] = -c0 * k
            y[2] = c3 * k
            y[3] = -c1 * k
            if not self.quadrature_control:
                y[4] = y[5] = 0.0
                return y
            # integral control of the quadrature channels (anti-windup), torque in sin(phi)
            kih = self.qc_ki * h
            n1, n3 = i1 + kih * c1, i3 + kih * c3
            u1, u3 = -n1, -n3
            lim = self.qc_torque_limit
            if abs(u1) > lim or abs(u3) > lim:
                n1, u1 = _anti_windup(i1, n1, c1, u1, 0.0, lim)
                n3, u3 = _anti_windup(i3, n3, c3, u3, 0.0, lim)
            x = self.state
            j -= 4
            x[j + 1] = n1
            x[j + 3] = n3
            _, s, g = self._held_references(ref_cos, ref_sin, f_est, h)
            y[4] = g * u1 * s
            y[5] = g * u3 * s
            return y
        # PI per channel with conditional integration (anti-windup), then clamp
        kp = self.fr_kp
        kih = self.fr_ki * h
        n0 = i0 + kih * c0
        n1 = i1 + kih * c1
        n2 = i2 + kih * c2
        n3 = i3 + kih * c3
        u0 = -(kp * c0 + n0)
        u1 = -(kp * c1 + n1)
        u2 = -(kp * c2 + n2)
        u3 = -(kp * c3 + n3)
        lim = self.torque_limit
        if abs(u0) > lim or abs(u1) > lim or abs(u2) > lim or abs(u3) > lim:
            n0, u0 = _anti_windup(i0, n0, c0, u0, kp, lim)
            n1, u1 = _anti_windup(i1, n1, c1, u1, kp, lim)
            n2, u2 = _anti_windup(i2, n2, c2, u2, kp, lim)
            n3, u3 = _anti_windup(i3, n3, c3, u3, kp, lim)
        x = self.state
        j -= 4
        x[j] = n0
        x[j + 1] = n1
        x[j + 2] = n2
        x[j + 3] = n3
        c, s, g = self._held_references(ref_cos, ref_sin, f_est, h)
        k = 1.0 / self.rebalance_scale_factor
        y[0] = -u2 * k
        y[1] = u0 * k
        y[2] = -u3 * k
        y[3] = u1 * k
        y[4] = g * (u0 * c + u1 * s)
        y[5] = g * (u2 * c + u3 * s)
        return y
