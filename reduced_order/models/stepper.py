"""Exact zero-order-hold stepping of the reduced-order model (the MemsGyro FMU's integrator).

For inputs held constant over a step of length h, rates included, the state advances as
``x(t + h) = Phi x(t) + Gamma u`` with ``[[Phi, Gamma], [0, I]] = expm(h [[A(W), B], [0, 0]])``:
no stability limit, and the step may change from call to call. The bounce block (x_1, force_1,
accel_1) does not depend on the rates; the drive-tilt block (theta_1..3 and their rates,
torque_1..3) does. (An imperfect device whose elastic coupling ties bounce to drive and tilt is
stepped as one block.) No step computes a matrix exponential on the hot path; two exact methods
share the work:

*Eigen path* (any step size). ``A(W)`` is diagonalisable and invertible. Each block is balanced
once by an exact power-of-two diagonal ``T`` (:func:`scipy.linalg.matrix_balance`, no
permutation; the states mix rad, rad/s ~ 1e5 rad and metres ~ 1e-9), and at the actual rates
``T^-1 A T = V diag(lam) V^-1`` (memoised per rate). Then, with ``g = expm1(lam h)``,

    x(t + h) = x + Re( T V [ g * (V^-1 T^-1 x + diag(1/lam) V^-1 T^-1 B u) ] ),

i.e. ``Phi - I = T V diag(g) V^-1 T^-1`` and ``Gamma = T V diag(g / lam) V^-1 T^-1 B`` (the
phi_1 term exact for small ``lam h``): one ``expm1`` of 8 numbers and two small products for any
h. For the coupled block of an imperfect device the small cross components of the eigenvectors
(drive-tilt eigenvectors in the bounce states and vice versa) are recomputed from the eigen
equations, since the eigensolver is only normwise accurate and the bounce rows (metres) would
inherit relative errors ~1e-11. Should the eigenvectors be ill-conditioned (near an exceptional
point; far outside the rates of a gyroscope) the step falls back to :func:`scipy.linalg.expm`.

*Dyson path* (a step size used repeatedly). ``A(W) = A(W*) + sum_i d_i A_i`` is affine in the
rates, so about an anchor rate ``W*`` (``d = W - W*``)

    Phi(W* + d) = Phi* + sum_i d_i L_i + sum_ij d_i d_j Q_ij + R3

with first- and second-order coefficients given exactly by matrix exponentials of block
upper-triangular matrices (Van Loan): ``expm([[X, E], [0, X]])`` holds ``L`` in its top-right
block, ``expm([[X, E, 0], [0, X, F], [0, 0, X]])`` holds ``Q``. The remainder is bounded by
``(h a |d|_1)^3 / 6`` (``a`` the largest gyroscopic rate gain g / M, about 2). Anchors sit on a
grid, ``W*_i = D(h) round(W_i / D(h))`` with the spacing ``D(h)`` (:meth:`ExactStepper.rate_grid`)
chosen so that the remainder stays below :data:`REMAINDER_TOLERANCE` (1e-13) of the state, the
size of the rounding error of the matrix exponential itself: every step is exact to rounding.
An anchor is a function of ``(h, W)`` only (for h = T_drive / 32 the grid spacing is about
13 rad/s: a handful of anchors cover +-20 rad/s). The combined 8 x 13 map is memoised for the
last ``(h, W)``: constant rates cost one matrix-vector product, changing rates two.

*Which path* (the decision state). A step size gets Dyson anchors once it was used in
``anchor_after`` consecutive steps (default 32); until then, and for step sizes that vary, the
eigen path is taken. The anchored step sizes (the last ``max_anchored_steps``) and the current
run's step size and count are the only history the result of a step depends on;
:meth:`ExactStepper.decision_state` and :meth:`ExactStepper.restore_decision_state` expose them
as plain JSON-able values, so that a saved FMU state (buffer plus decision state) restored into a
fresh instance repeats the trajectory bit for bit. All other caches are pure memos (bounded,
emptied when full).

The stepper works in place on one buffer (:data:`BUFFER`), which the FMU exposes as its
variables and saves as its FMU state.

numpy and scipy only: vendored into the MemsGyro FMU.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np
from scipy.linalg import expm, matrix_balance

from ..signals import MECHANICAL_INPUTS, MEMS_GYRO_OUTPUTS, RATES, names
from .modal_model import ModalModel

__all__ = ["BUFFER", "STATE_POSITIONS", "REMAINDER_TOLERANCE", "ExactStepper"]

#: layout of the stepper buffer: the 8 states (in the FMU's output order), the 5 held inputs,
#: the 3 rates
BUFFER = names(MEMS_GYRO_OUTPUTS + MECHANICAL_INPUTS + RATES)
_DT_Z = [0, 1, 2, 3, 4, 5, 8, 9, 10]  # drive-tilt states and inputs in the buffer
_BO_Z = [6, 7, 11, 12]  # bounce state and inputs in the buffer
#: relative size of the neglected third-order Dyson term, ``(h a |d|_1)^3 / 6``
REMAINDER_TOLERANCE = 1e-13
_PAIRS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
_DT_STATES = [0, 1, 2, 4, 5, 6]  # drive-tilt states in the ModalModel state vector
_BO_STATES = [3, 7]
#: buffer position of each ModalModel state (theta_1..3, x_1, their rates)
STATE_POSITIONS = (0, 1, 2, 6, 3, 4, 5, 7)
_STATE_POS = list(STATE_POSITIONS)
_MONOMIALS = 10
#: the Dyson anchors of each model (keyed by a digest of its generator matrices): a pure memo,
#: shared so that new instances of the same FMU (sweeps, repeated simulations) reuse them; each
#: model's dict is bounded by the stepper's ``cache_size``, and at most _MAX_SHARED_MODELS
#: models are kept
_SHARED_ANCHORS: dict[bytes, dict] = {}
_MAX_SHARED_MODELS = 16  # 1, d1, d2, d3, d1^2, d1 d2, d1 d3, d2^2, d2 d3, d3^2
#: eigenvector condition number (1-norm) above which the eigen path falls back to expm
_MAX_CONDITION = 1e4
_DECISION_KEYS = ("anchored_steps", "run_step", "run_count")


def _refine_across_groups(As: np.ndarray, lam: np.ndarray, V: np.ndarray,
                          Vinv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Recompute the small cross-group components of the eigenvectors of the coupled block.

    The eigensolver is accurate relative to the norm of each eigenvector, so the components of a
    drive-tilt eigenvector in the bounce states (and vice versa), small where the coupling is
    weak, carry absolute errors ~ eps and hence large relative ones, which the bounce rows
    (weighted far more than the balancing suggests: metres ~ 1e-9) inherit. Given the dominant
    group's components, the others follow from a well-conditioned solve of the eigen
    equations: ``v_o = -(A_oo - lam)^-1 A_od v_d`` (right), ``w_o = -w_d A_do (A_oo - lam)^-1``
    (left, the rows of ``V^-1``).
    """
    V, Vinv = V.copy(), Vinv.copy()
    groups = (np.arange(6), np.arange(6, 8))
    for k in range(len(lam)):
        d = int(np.linalg.norm(V[groups[1], k]) > np.linalg.norm(V[groups[0], k]))
        dg, og = groups[d], groups[1 - d]
        shifted = As[np.ix_(og, og)] - lam[k] * np.eye(len(og))
        if np.linalg.cond(shifted) > _MAX_CONDITION:  # near resonance of the two groups
            continue
        V[og, k] = -np.linalg.solve(shifted, As[np.ix_(og, dg)] @ V[dg, k])
        Vinv[k, og] = -np.linalg.solve(shifted.T, As[np.ix_(dg, og)].T @ Vinv[k, dg])
    return V, Vinv


class ExactStepper:
    """Exact ZOH discretisation of :class:`~reduced_order.models.modal_model.ModalModel`.

    Parameters
    ----------
    model : ModalModel
        The modal equations (8 states, 5 held inputs, 3 held rates).
    cache_size : int
        Number of rate anchors and of eigendecompositions kept (each memo is emptied when
        full; results do not depend on it).
    anchor_after : int
        Consecutive steps of one size after which that size gets Dyson anchors (>= 1).
    max_anchored_steps : int
        Number of anchored step sizes remembered (the oldest is dropped first; >= 1).
    """

    def __init__(self, model: ModalModel, cache_size: int = 256, anchor_after: int = 32,
                 max_anchored_steps: int = 8) -> None:
        if int(anchor_after) < 1 or int(max_anchored_steps) < 1 or int(cache_size) < 1:
            raise ValueError("cache_size, anchor_after and max_anchored_steps must be >= 1")
        self.model = model
        #: distinct Dyson anchors this stepper has stepped with (computed here or found in the
        #: memo that the steppers of an equal model share; benchmarks, tests)
        self.anchor_count = 0
        self._anchors_used: set = set()
        self.eigen_count = 0  #: eigendecompositions computed so far (benchmarks, tests)
        A0, B = model.state_matrices()
        # generator [[A, B], [0, 0]] and its rate derivatives, in buffer coordinates
        self._gen = np.zeros((13, 13))
        self._gen[np.ix_(_STATE_POS, _STATE_POS)] = A0
        self._gen[np.ix_(_STATE_POS, range(8, 13))] = B
        self._dgen = np.zeros((3, 13, 13))
        for i in range(3):
            rates = np.zeros(3)
            rates[i] = 1.0
            self._dgen[i][np.ix_(_STATE_POS, _STATE_POS)] = model.state_matrices(rates)[0] - A0
        # blocks (state rows, z columns, rate dependent): the bounce block separates unless an
        # imperfect device couples it to drive and tilt
        dt_rows, bo_rows = list(range(6)), [6, 7]
        coupled = (np.any(self._gen[np.ix_(dt_rows, _BO_Z)])
                   or np.any(self._gen[np.ix_(bo_rows, _DT_Z)])
                   or np.any(self._dgen[:, bo_rows, :]))
        self._blocks = ([(list(range(8)), list(range(13)), True)] if coupled else
                        [(dt_rows, _DT_Z, True), (bo_rows, _BO_Z, False)])
        gain = float(np.max(np.abs(self._dgen)))  # largest g / M [1]
        self._reach = (6.0 * REMAINDER_TOLERANCE) ** (1.0 / 3.0) / max(gain, 1e-300)
        # eigen path: each block balanced once by a power-of-two diagonal T (rate independent:
        # the rates only couple velocities to velocities); T^-1 A T, its rate derivatives and
        # T^-1 B kept per block; the rate-independent blocks decomposed once
        self._eigen_blocks = []
        for rows, cols, rate_dependent in self._blocks:
            A = self._gen[np.ix_(rows, rows)]
            sc = matrix_balance(A, permute=False, separate=True)[1][0]
            n = len(rows)
            dA = self._dgen[:, rows][:, :, rows] / sc[None, :, None] * sc[None, None, :]
            self._eigen_blocks.append({
                "rows": (rows[0], rows[-1] + 1), "cols": np.array(cols), "s": sc,
                "A": A / sc[:, None] * sc[None, :], "dA": dA.reshape(3, n * n),
                "B": self._gen[np.ix_(rows, cols[n:])] / sc[:, None],
                "dependent": rate_dependent, "coupled": n == 8})
        static = (np.zeros(8, complex), np.zeros((8, 16)), np.zeros((16, 13)))
        for blk in self._eigen_blocks:
            if not blk["dependent"]:
                data = self._block_eigen(blk, (0.0, 0.0, 0.0))
                if data is None:
                    static = None
                    break
                r0, r1 = blk["rows"]
                static[0][r0:r1], static[1][r0:r1, 2 * r0:2 * r1] = data[0], data[1]
                static[2][2 * r0:2 * r1, blk["cols"]] = data[2]
        self._eigen_static = static
        self._cache_size = int(cache_size)
        self._anchor_after = int(anchor_after)
        self._max_anchored = int(max_anchored_steps)
        # pure memos
        # (h, i1, i2, i3) -> Dyson stack (10, 104), shared by the steppers of equal models
        if len(_SHARED_ANCHORS) >= _MAX_SHARED_MODELS:
            _SHARED_ANCHORS.clear()
        self._anchors = _SHARED_ANCHORS.setdefault(
            hashlib.sha256(self._gen.tobytes() + self._dgen.tobytes()).digest(), {})
        self._eigen: dict = {}  # rates -> (lam, left, right) or None (expm fallback)
        self._grid = (None, 0.0)  # (h, rate grid spacing)
        self._map_key: tuple | None = None  # (h, rates) of the memoised Dyson map
        self._cell: tuple = (None, None)  # (anchor key, stack) of the last Dyson step
        self._mono = np.ones(_MONOMIALS)  # 1, d1, d2, d3, d1^2, d1 d2, ... (see _anchor)
        self._map_flat = np.empty(8 * 13)
        self._map = self._map_flat.reshape(8, 13)
        self._work = np.empty(8)
        self._t = np.empty(8, complex)
        self._w = np.empty(8, complex)
        self._w_real = self._w.view(float)
        # decision state
        self._anchored: tuple = ()
        self._run_step = 0.0
        self._run_count = 0

    # ------------------------------------------------------------------ decision state
    def decision_state(self) -> dict:
        """The history a step's result depends on, as plain JSON-able values.

        Returns
        -------
        dict
            ``anchored_steps`` (list of float, the step sizes [s] with Dyson anchors, oldest
            first), ``run_step`` (float, the step size [s] of the current run of equal steps,
            0.0 before the first step) and ``run_count`` (int, its length, capped at
            ``anchor_after``).
        """
        return {"anchored_steps": list(self._anchored), "run_step": self._run_step,
                "run_count": self._run_count}

    def decision_snapshot(self) -> tuple:
        """The decision state as an opaque tuple, cheap enough to take before every step
        (undo a rejected step with :meth:`restore_decision_snapshot`)."""
        return self._anchored, self._run_step, self._run_count

    def restore_decision_snapshot(self, snapshot: tuple) -> None:
        """Restore a :meth:`decision_snapshot` of this stepper.

        Parameters
        ----------
        snapshot : tuple
            As returned by :meth:`decision_snapshot`.
        """
        self._anchored, self._run_step, self._run_count = snapshot

    def restore_decision_state(self, state: dict) -> None:
        """Restore a :meth:`decision_state` (e.g. from a saved FMU state).

        Parameters
        ----------
        state : dict
            As returned by :meth:`decision_state` (after a JSON round trip, too).

        Raises
        ------
        ValueError
            If ``state`` is malformed; the stepper is then unchanged.
        """
        if not isinstance(state, dict) or sorted(state) != sorted(_DECISION_KEYS):
            raise ValueError(f"decision state must be a dict with keys {_DECISION_KEYS}")

        def step_size(v: object, what: str) -> float:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"{what} must be a finite number, got {v!r}")
            return float(v)

        steps = state["anchored_steps"]
        if not isinstance(steps, (list, tuple)) or len(steps) > self._max_anchored:
            raise ValueError(f"anchored_steps must be a list of at most {self._max_anchored} "
                             "step sizes")
        anchored = tuple(step_size(v, "anchored step size") for v in steps)
        if len(set(anchored)) != len(anchored) or any(v == 0.0 for v in anchored):
            raise ValueError("anchored_steps must be distinct non-zero step sizes")
        run_step = step_size(state["run_step"], "run_step")
        count = state["run_count"]
        if (isinstance(count, bool) or not isinstance(count, (int, np.integer))
                or not 0 <= count <= self._anchor_after):
            raise ValueError(f"run_count must be an integer in [0, {self._anchor_after}], "
                             f"got {count!r}")
        self._anchored, self._run_step, self._run_count = anchored, run_step, int(count)

    # ------------------------------------------------------------------ building blocks
    def _generator(self, rates: tuple[float, float, float]) -> np.ndarray:
        return self._gen + np.tensordot(rates, self._dgen, axes=1)

    def rate_grid(self, h: float) -> float:
        """Spacing of the anchor rates for step ``h`` [rad/s].

        Within half a spacing of its anchor on each axis, ``|d|_1 <= 1.5 D``, the Dyson
        remainder stays below :data:`REMAINDER_TOLERANCE`.

        Parameters
        ----------
        h : float
            Step size [s].

        Returns
        -------
        float
            Grid spacing ``D(h)`` [rad/s].
        """
        return self._reach / (1.5 * abs(h))

    def _anchor(self, h: float, rates: tuple[float, float, float]) -> np.ndarray:
        """Exact map and its first and second rate derivatives at ``rates``, as one
        10 x (8 x 13) stack acting on ``buf[:13]`` (monomials 1, d1, ..., d3^2)."""
        G = self._generator(rates)
        stack = np.zeros((_MONOMIALS, 8, 13))
        for rows, cols, rate_dependent in self._blocks:
            X = h * G[np.ix_(cols, cols)]
            r, n = len(rows), len(cols)
            stack[0][np.ix_(rows, cols)] = expm(X)[:r]
            if not rate_dependent:
                continue
            E = h * self._dgen[:, cols][:, :, cols]

            def van_loan(*blocks: np.ndarray) -> np.ndarray:
                """Top-right block of expm of the block bidiagonal [[X, E1, ..], [0, X, ..] ..]."""
                k = len(blocks) + 1
                big = np.zeros((k * n, k * n))
                for m in range(k):
                    big[m * n:(m + 1) * n, m * n:(m + 1) * n] = X
                for m, Em in enumerate(blocks):
                    big[m * n:(m + 1) * n, (m + 1) * n:(m + 2) * n] = Em
                return expm(big)[:r, (k - 1) * n:]

            first = [van_loan(E[i]) for i in range(3)]  # Frechet derivatives L_i
            diag = [van_loan(E[i], E[i]) for i in range(3)]  # Q_ii
            # d_i d_j (i != j) carries Q_ij + Q_ji = Q(Ei + Ej) - Q_ii - Q_jj (polarisation)
            second = [diag[i] if i == j else
                      van_loan(E[i] + E[j], E[i] + E[j]) - diag[i] - diag[j] for i, j in _PAIRS]
            for k, coeff in enumerate(first + second, start=1):
                stack[k][np.ix_(rows, cols)] = coeff
        return stack.reshape(_MONOMIALS, 8 * 13)

    def _block_eigen(self, blk: dict, rates: tuple[float, float, float]) -> tuple | None:
        """Eigen data of one block at ``rates``: ``lam``, ``T V`` and ``[P, diag(1/lam) P B]``
        (``P = V^-1 T^-1``) in interleaved real form, or None if ill-conditioned."""
        As = blk["A"]
        if blk["dependent"]:
            As = As + np.dot(rates, blk["dA"]).reshape(As.shape)
        lam, V = np.linalg.eig(As)
        # complex even when every mode is overdamped (numpy then returns real eigenpairs)
        lam, V = lam.astype(complex), V.astype(complex)
        Vinv = np.linalg.inv(V)
        if (not np.all(np.isfinite(Vinv)) or np.any(lam == 0.0)
                or np.linalg.norm(V, 1) * np.linalg.norm(Vinv, 1) > _MAX_CONDITION):
            return None
        if blk["coupled"]:  # componentwise accuracy across drive-tilt and bounce
            V, Vinv = _refine_across_groups(As, lam, V, Vinv)
        s = blk["s"]
        right = np.concatenate((Vinv / s[None, :], (Vinv @ blk["B"]) / lam[:, None]), axis=1)
        # interleaved real forms: (right_int z).view(complex) = right z and
        # left_int w.view(float) = Re(left w)
        return (lam, np.conj(s[:, None] * V).view(float),
                np.ascontiguousarray(right.T.copy().view(float).T))

    def _eigen_data(self, rates: tuple[float, float, float]) -> tuple | None:
        """(lam (8,), left (8, 16), right (16, 13)) for all blocks at ``rates`` (the complex
        ``T V`` and ``[P, diag(1/lam) P B]`` in interleaved real form), or None."""
        if self._eigen_static is None:
            return None
        lam, left, right = (a.copy() for a in self._eigen_static)
        for blk in self._eigen_blocks:
            if blk["dependent"]:
                data = self._block_eigen(blk, rates)
                self.eigen_count += 1
                if data is None:
                    return None
                r0, r1 = blk["rows"]
                lam[r0:r1], left[r0:r1, 2 * r0:2 * r1] = data[0], data[1]
                right[2 * r0:2 * r1, blk["cols"]] = data[2]
        return lam, left, right

    def _anchor_new_step(self, h: float) -> bool:
        """After the decision-state update for a step ``h`` not anchored yet: anchor it (True)
        if the current run of steps ``h`` is long enough."""
        if self._run_count < self._anchor_after:
            return False
        self._anchored = (self._anchored + (h,))[-self._max_anchored:]
        return True

    # ------------------------------------------------------------------ stepping
    def advance(self, buf: np.ndarray, h: float) -> None:
        """Advance ``buf`` (layout :data:`BUFFER`) in place by one step ``h`` [s].

        The states are replaced by those after the step, with the inputs (N m, N, m/s^2) and
        rates (rad/s) in ``buf`` held over it. This is the FMU's hot path. The result depends
        only on ``buf``, ``h`` and :meth:`decision_state`. Non-finite rates or step give
        non-finite states; ``h = 0`` leaves ``buf`` (and the decision state) unchanged.

        Parameters
        ----------
        buf : ndarray, shape (16,)
            States, held inputs and rates in the order of :data:`BUFFER` (SI units); its first
            8 entries are overwritten.
        h : float
            Step size [s].
        """
        rates = tuple(buf[13:16].tolist())
        h = float(h)
        if h == 0.0 or not math.isfinite(h):
            if h != 0.0:
                buf[:8] = np.nan
            return
        # decision (inline: hot path)
        if h == self._run_step:
            if self._run_count < self._anchor_after:
                self._run_count += 1
        else:
            self._run_step, self._run_count = h, 1
        if h in self._anchored or self._anchor_new_step(h):
            if (h, rates) != self._map_key and not self._dyson_map(h, rates):
                buf[:8] = np.nan
                return
            np.dot(self._map, buf[:13], out=self._work)
            buf[:8] = self._work
            return
        data = self._eigen.get(rates, False)
        if data is False:
            if not all(map(math.isfinite, rates)):
                buf[:8] = np.nan
                return
            if len(self._eigen) >= self._cache_size:
                self._eigen.clear()
            data = self._eigen[rates] = self._eigen_data(rates)
        if data is None:  # ill-conditioned eigenvectors: direct matrix exponential
            buf[:8] = self.exact_matrix(h, rates) @ buf[:13]
            return
        # x += Re(left diag(expm1(lam h)) right z), complex parts interleaved in real arrays
        lam, left, right = data
        t = self._t
        np.multiply(lam, h, out=t)
        np.expm1(t, out=t)
        np.dot(right, buf[:13], out=self._w_real)
        np.multiply(self._w, t, out=self._w)
        np.dot(left, self._w_real, out=self._work)
        buf[:8] += self._work

    def _dyson_map(self, h: float, rates: tuple[float, float, float]) -> bool:
        """Memoise the Dyson map for ``(h, rates)`` in ``self._map``; False if not finite."""
        r1, r2, r3 = rates
        if self._grid[0] != h:
            self._grid = (h, self.rate_grid(h))
        spacing = self._grid[1]
        try:
            key = (h, round(r1 / spacing), round(r2 / spacing), round(r3 / spacing))
        except (ValueError, OverflowError):  # nan or inf rates
            return False
        if key != self._cell[0]:  # another grid cell than the last step's
            stack = self._anchors.get(key)
            if stack is None:
                if len(self._anchors) >= self._cache_size:
                    self._anchors.clear()
                stack = self._anchors[key] = self._anchor(
                    h, (key[1] * spacing, key[2] * spacing, key[3] * spacing))
            self._cell = (key, stack)
            if key not in self._anchors_used:
                if len(self._anchors_used) >= self._cache_size:
                    self._anchors_used.clear()
                self._anchors_used.add(key)
                self.anchor_count += 1
        mono = self._mono
        mono[1] = d1 = r1 - key[1] * spacing
        mono[2] = d2 = r2 - key[2] * spacing
        mono[3] = d3 = r3 - key[3] * spacing
        mono[4:] = (d1 * d1, d1 * d2, d1 * d3, d2 * d2, d2 * d3, d3 * d3)
        np.dot(mono, self._cell[1], out=self._map_flat)
        self._map_key = (h, rates)
        return True

    def step(self, x: np.ndarray, h: float, rates: tuple[float, float, float],
             inputs: np.ndarray) -> np.ndarray:
        """State after one step with held rates and inputs; ``x`` is not modified.

        Parameters
        ----------
        x : ndarray, shape (8,)
            State in ModalModel order ``(theta_1..3 [rad], x_1 [m], their rates [rad/s, m/s])``.
        h : float
            Step size [s].
        rates : tuple of 3 floats
            Die angular rate ``(W1, W2, W3)`` [rad/s], held over the step.
        inputs : ndarray, shape (5,)
            torque_1..3 [N m], force_1 [N], accel_1 [m/s^2], held over the step.

        Returns
        -------
        ndarray, shape (8,)
            The state after the step (ModalModel order).
        """
        buf = self.pack(x, inputs, rates)
        self.advance(buf, h)
        return self.unpack(buf)

    @staticmethod
    def pack(x: np.ndarray, inputs: np.ndarray, rates) -> np.ndarray:
        """Buffer (:data:`BUFFER`) from a ModalModel state, the 5 inputs and the 3 rates.

        Parameters
        ----------
        x : ndarray, shape (8,)
            State in ModalModel order (theta_1..3 [rad], x_1 [m], their rates [rad/s, m/s]).
        inputs : ndarray, shape (5,)
            torque_1..3 [N m], force_1 [N], accel_1 [m/s^2].
        rates : array_like, shape (3,)
            Die angular rate ``(W1, W2, W3)`` [rad/s].

        Returns
        -------
        ndarray, shape (16,)
            The buffer.
        """
        x = np.asarray(x, dtype=float)
        return np.concatenate((x[_DT_STATES], x[_BO_STATES], np.asarray(inputs, float),
                               np.asarray(rates, float)))

    @staticmethod
    def unpack(buf: np.ndarray) -> np.ndarray:
        """ModalModel state (theta_1..3, x_1, their rates) from a buffer.

        Parameters
        ----------
        buf : ndarray, shape (16,)
            Buffer in the layout of :data:`BUFFER` (only its first 8 entries are read).

        Returns
        -------
        ndarray, shape (8,)
            State in ModalModel order (theta_1..3 [rad], x_1 [m], their rates [rad/s, m/s]).
        """
        x = np.empty(8)
        x[_DT_STATES] = buf[:6]
        x[_BO_STATES] = buf[6:8]
        return x

    def exact_matrix(self, h: float, rates: tuple[float, float, float]) -> np.ndarray:
        """``[Phi, Gamma]`` (8 x 13, acting on ``buf[:13]``) by one direct matrix exponential
        of the whole system (reference).

        Parameters
        ----------
        h : float
            Step size [s].
        rates : tuple of 3 floats
            Die angular rate ``(W1, W2, W3)`` [rad/s], held over the step.

        Returns
        -------
        ndarray, shape (8, 13)
            Rows: the states in buffer order; columns: ``buf[:13]`` (states, then inputs).
        """
        return expm(h * self._generator(rates))[:8]
