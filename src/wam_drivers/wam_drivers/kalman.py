"""Kalman filters for motor velocity from quantized encoder angles (thesis appendix C.2).

The model of Eqs. C.2.1–C.2.2 (Bélanger et al.) is a chain of integrators driven by white
noise: for ``order = 2`` the state is ``[x, v]`` (motor angle and velocity), ``ẋ = v``,
``v̇ = w``, with ``w`` white of intensity (power spectral density) ``Q`` (rad²/s³), and the
measurement ``y = x + e`` with the quantization error ``e``. ``order = 3`` adds the
acceleration to the state and drives the jerk instead (a constant-acceleration model, our
extension beyond the thesis).

Discretization at the sample period ``T`` (exact): ``F = exp(A T)`` and
``Q_d = ∫₀ᵀ exp(A s) B Q Bᵀ exp(Aᵀ s) ds``, in closed form for an integrator chain
(:func:`chain_discretization`; the tests check it against Van Loan's matrix exponential);
for ``order = 2``

    F = [[1, T], [0, 1]],   Q_d = Q [[T³/3, T²/2], [T²/2, T]],

and the gain is the usual ``k = P⁻ Hᵀ (H P⁻ Hᵀ + R)⁻¹`` with ``H = [1, 0]``. The printed
equations have index errors: C.2.4 projects ``P(t|t−1)`` on ``[0, 1]ᵀ`` instead of ``Hᵀ``
(``k = P[:, 1] / (P[0, 1] + R)``), and C.2.7 writes ``B_d ≈ T Q [0, 1]ᵀ [1, 0]``, which is
not even symmetric and puts no noise on the velocity; taken literally the filter's velocity
gain tends to ``1/T``, i.e. finite differencing.

Measurement noise: the thesis writes the quantization variance as "θ_m/3". The driver reports
the centre of each count (``Transmission.joint_positions_from_counts``), so the error is
uniform on ``[−q/2, q/2]`` with variance ``q²/12`` for the quantum ``q`` (our default,
:func:`quantization_variance`); "θ_m/3" is read as ``θ_m²/3``, the variance of an error
uniform on ``[−θ_m, θ_m]`` (four times larger; :func:`thesis_variance`). Taken literally,
``θ_m/3`` is not a variance at all (its unit is rad, and its value depends on whether θ_m is
in degrees or radians). The steady-state filter depends on ``Q/R`` only, so the two choices
give the same family of filters, shifted by a factor 4 in ``Q``.

The motors are independent, so :class:`KinematicKalman` runs one filter per channel, stacked
into one ``filterpy.kalman.KalmanFilter`` with block-diagonal matrices (the same numbers as
separate filters, one predict/update call per cycle). At a constant period the covariance
recursion converges to its steady state (the discrete Riccati equation, :func:`steady_state_gain`);
once no entry of the posterior covariance changes by more than :data:`CONVERGED` (relative)
in a step, the gain is converged and the filter goes on with it, ``x ← F x + K (y − H F x)``
per channel, without filterpy's 12 × 12 covariance update (~150 µs a step on the 2-core
machine, against ~5 µs), until the period changes.

A lost sample (a gap of whole periods) changes the period for one step. The filter runs
the exact step over the gap, and one more at the period, then takes the steady state
of the nominal period again (its gain and covariance, from the Riccati equation at
construction: with samples lost every few cycles from the start, the recursion would never
converge to it). From the steady state both exact steps depend on the gap's length only, so
their gains are computed once per length (:class:`OffNominal`, filterpy's arithmetic) and a
gap costs two steady steps (~40 µs against ~500 µs for filterpy's two). Lost samples in a
row, or a new period, take that period's steady state at once (and the exact step back from
it): under load the loop fell into a half-rate mode, every other sample lost, that
filterpy's steps at each gap kept up. The never-frozen
recursion would instead leave the steady state for the ~90 samples its covariance takes to
converge again (order 3), each with the full update: under
load, one lost sample cost 14 ms of CPU over the next 90 cycles, and lost samples came every
few cycles, so the filter stayed in the full recursion and kept the loop late. On seeded
quantized motions with 2–10 % of the samples lost, the velocity errors against the truth are
those of the never-frozen recursion: RMS within 1 %, the largest within 2 %
(``test_drivers_kalman``, ``bench_estimator.py``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from filterpy.kalman import KalmanFilter
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import block_diag, solve_discrete_are

ORDERS = (2, 3)  # [x, v] (Eqs. C.2.1–C.2.2) and [x, v, a]
INITIAL_SPREAD = 100.0  # initial derivative uncertainty, in σ_e / T^j
# Relative change of the posterior covariance in one step below which the gain is taken as
# converged (the estimates then differ from the full recursion's by that order).
CONVERGED = 1e-12
# Periods closer than this (s) share one discretization: stamps are whole nanoseconds, and the
# difference of two stamps in float seconds carries ~1e-16 s of rounding that must not count.
PERIOD_RESOLUTION = 1e-9
OFF_NOMINAL_KEPT = 64  # periods whose off-nominal steps are cached (stamps of lost samples)


def chain_discretization(order: int, period: float) -> tuple[NDArray, NDArray]:
    """Exact discretization ``(F, Q_d/Q)`` of ``order`` integrators (Eq. C.2.1), closed form.

    ``F_ij = T^(j−i)/(j−i)!`` (``j ≥ i``) and ``Q_d,ij = T^(2n−1−i−j) / ((2n−1−i−j) (n−1−i)!
    (n−1−j)!)`` for ``n = order``: for ``order = 2`` the ``F`` and ``Q_d/Q`` of the module
    docstring, and for 3 ``Q_d/Q = [[T⁵/20, T⁴/8, T³/6], [T⁴/8, T³/3, T²/2], [T³/6, T²/2, T]]``.
    No matrix exponential, so the filter may rediscretize at every sample's actual period.
    """
    if order not in ORDERS:
        raise ValueError(f"order must be one of {ORDERS}, got {order}")
    i, j = np.indices((order, order))
    lag = j - i
    F = np.where(lag >= 0, period ** np.maximum(lag, 0) / _factorial(np.maximum(lag, 0)), 0.0)
    power = 2 * order - 1 - i - j
    Q = period**power / (power * _factorial(order - 1 - i) * _factorial(order - 1 - j))
    return F, Q


def _factorial(n: NDArray) -> NDArray:
    return np.array([math.factorial(k) for k in n.ravel()], dtype=float).reshape(n.shape)


def quantization_variance(quantum: float) -> float:
    """Variance ``q²/12`` of an error uniform on ``[−q/2, q/2]`` (count centres reported)."""
    return quantum**2 / 12.0


def thesis_variance(quantum: float) -> float:
    """The thesis' "θ_m/3" read as ``θ_m²/3``: an error uniform on ``[−θ_m, θ_m]``."""
    return quantum**2 / 3.0


MEASUREMENT_NOISE = {"quantization": quantization_variance, "thesis": thesis_variance}


class OffNominal(NamedTuple):
    """The cached steps at one period off the nominal one: per-channel ``Fᵀ``; from the
    nominal steady state the gap step's gain columns and posterior covariance and the next
    (nominal) step's gain columns; the period's own steady state (gain columns, stacked gain,
    covariance) and the nominal step's gain columns from it."""

    transition: NDArray
    gap_gain: NDArray
    gap_covariance: NDArray
    gap_next_gain: NDArray
    run_gain: NDArray
    run_stacked_gain: NDArray
    run_covariance: NDArray
    run_next_gain: NDArray


def _kalman_update(
    F: NDArray, Q: NDArray, H: NDArray, R: NDArray, P: NDArray
) -> tuple[NDArray, NDArray]:
    """``(K, P⁺)`` of one predict/update from the posterior ``P``, as filterpy computes them:
    ``P⁻ = F P Fᵀ + Q``, ``K = P⁻ Hᵀ (H P⁻ Hᵀ + R)⁻¹``,
    ``P⁺ = (I − K H) P⁻ (I − K H)ᵀ + K R Kᵀ``."""
    prior = F @ P @ F.T + Q
    gain = prior @ H.T @ np.linalg.inv(H @ prior @ H.T + R)
    I_KH = np.eye(len(P)) - gain @ H
    return gain, I_KH @ prior @ I_KH.T + gain @ R @ gain.T


class KinematicKalman:
    """Per-channel Kalman filters of an integrator chain (Eqs. C.2.1–C.2.2 for ``order = 2``).

    Args:
        order: 2 (position, velocity; white acceleration) or 3 (… acceleration; white jerk).
        intensity: per channel, the white noise intensity ``Q`` (rad²/s³ for order 2,
            rad²/s⁵ for order 3).
        measurement_variance: per channel, ``R`` (rad²).
        period: the nominal sample period ``T`` (s); :meth:`step` may pass the actual one.
        steady_state: go on with the steady state once converged and after gaps (the
            default); ``False``: filterpy's full recursion at every sample (the reference the
            tests and ``bench_estimator.py`` compare with, ~150 µs a step).
    """

    def __init__(
        self,
        order: int,
        intensity: ArrayLike,
        measurement_variance: ArrayLike,
        period: float,
        steady_state: bool = True,
    ) -> None:
        if order not in ORDERS:
            raise ValueError(f"order must be one of {ORDERS}, got {order}")
        self.order = order
        self.intensity = np.asarray(intensity, dtype=float)
        self.channels = self.intensity.size
        R = np.broadcast_to(np.asarray(measurement_variance, dtype=float), (self.channels,))
        self.filter = KalmanFilter(dim_x=order * self.channels, dim_z=self.channels)
        H1 = np.zeros((1, order))
        H1[0, 0] = 1.0
        self.filter.H = block_diag(*[H1] * self.channels)
        self.filter.R = np.diag(R)
        self.filter.F = np.zeros((order * self.channels,) * 2)
        self.filter.Q = np.zeros((order * self.channels,) * 2)
        self._position = np.arange(self.channels) * order  # state index of each channel's x
        blocks = np.arange(self.channels)[:, None, None] * order
        rows, cols = np.indices((order, order))
        self._block = ((blocks + rows).ravel(), (blocks + cols).ravel())  # the diagonal blocks
        self.period = math.nan
        self.converged_gain: NDArray | None = None  # K once the recursion converged
        self._steady_gain = np.zeros((self.channels, order))  # K's per-channel columns
        self._states = np.zeros((self.channels, order))  # x per channel, a view of filter.x
        self._transition = np.eye(order)  # one channel's F at :attr:`period`, transposed
        self.set_period(period)
        self.steady_state = steady_state
        # the steady state (period, K, P) the filter returns to after a gap
        self._steady = self._steady_state(period) if steady_state else None
        self._off_nominal: dict[int, OffNominal] = {}  # by period (PERIOD_RESOLUTION units)
        self._pending: NDArray | None = None  # gain columns of a step back at the nominal one
        self.initialized = False

    def set_period(self, period: float) -> None:
        """Rediscretize (F, Q_d) at ``period`` (s) unless it is within
        :data:`PERIOD_RESOLUTION` of the current one (closed form, in place)."""
        if abs(period - self.period) <= PERIOD_RESOLUTION:
            return
        F1, Q1 = chain_discretization(self.order, period)
        self._transition = F1.T.copy()
        self.filter.F[self._block] = np.tile(F1.ravel(), self.channels)
        self.filter.Q[self._block] = np.outer(self.intensity, Q1.ravel()).ravel()
        self.period = period
        self.converged_gain = None
        self._gap = True  # the next step at the steady state's period takes it again

    def initialize(self, positions: ArrayLike, velocities: ArrayLike | None = None) -> None:
        """Start at ``positions`` (and ``velocities``, default 0) with a wide covariance.

        Position variance ``R``; the j-th derivative gets the standard deviation
        ``INITIAL_SPREAD · σ_e / T^j``, so the first few samples decide.
        """
        f = self.filter
        x = np.zeros(f.dim_x)
        x[self._position] = positions
        if velocities is not None:
            x[self._position + 1] = velocities
        f.x = x.reshape(-1, 1)
        self._states = f.x.reshape(self.channels, self.order)
        P = np.zeros((f.dim_x, f.dim_x))
        for r, start in zip(np.diag(f.R), self._position, strict=True):
            spread = [r] + [
                r * (INITIAL_SPREAD / self.period**j) ** 2 for j in range(1, self.order)
            ]
            P[start : start + self.order, start : start + self.order] = np.diag(spread)
        f.P = P
        self.initialized = True
        self.converged_gain = None
        self._gap = False  # the start-up transient converges by itself
        self._pending = None

    def reset(self) -> None:
        """The next :meth:`step` re-initializes the filter at its measurement."""
        self.initialized = False

    def step(self, positions: NDArray, period: float | None = None) -> tuple[NDArray, NDArray]:
        """One predict/update with the measured ``positions``; returns ``(x̂, v̂)`` per channel.

        The first call initializes the filter at the measurement (zero velocity).
        """
        if not self.initialized:
            self.initialize(positions)
        elif not self._off_nominal_step(positions, period):
            if period is not None:
                self.set_period(period)
            if self.converged_gain is None:
                self._full_step(positions)
            else:
                self._gain_step(positions, self._transition, self._steady_gain)
        x = self._states
        return x[:, 0].copy(), x[:, 1].copy()

    def _off_nominal_step(self, positions: NDArray, period: float | None) -> bool:
        """A step off the nominal period (and the one back at it) by gains cached per period
        (:class:`OffNominal`), while the filter has the nominal steady state to return to:

        * from the nominal steady state, a gap's exact step and the exact next one (the same
          numbers as filterpy's, from the same prior covariance);
        * after a step off the nominal period, another one (lost samples in a row, or a new
          period) with that period's steady state, then the exact step back from it.

        Each costs a steady step: filterpy's take ~0.25 ms, and under load lost samples came
        in runs (the loop at half rate, every other sample lost, each gap's filterpy steps
        making the next cycle late). False: not such a step (the caller's general path).
        """
        steady = self._steady
        if steady is None or abs(steady[0] - self.period) > PERIOD_RESOLUTION:
            return False  # no nominal steady state (full recursion, or the general path's)
        pending, self._pending = self._pending, None
        if period is None or abs(period - self.period) <= PERIOD_RESOLUTION:
            if pending is None:
                return False
            self._gain_step(positions, self._transition, pending)
            self.filter.P = steady[2].copy()
            self._freeze(steady[1])
            return True
        if pending is None and self.converged_gain is None:
            return False  # still converging (the start): the general path
        key = round(period / PERIOD_RESOLUTION)
        off = self._off_nominal.get(key)
        if off is None:
            if len(self._off_nominal) >= OFF_NOMINAL_KEPT:
                self._off_nominal.clear()
            off = self._off_nominal[key] = self._off_nominal_steps(period)
        if pending is None:  # from the nominal steady state: the gap's exact step
            self._gain_step(positions, off.transition, off.gap_gain)
            self.filter.P, self.converged_gain = off.gap_covariance.copy(), None
            self._pending = off.gap_next_gain
        else:  # off the nominal period again: that period's steady state
            self._gain_step(positions, off.transition, off.run_gain)
            self.filter.P, self.converged_gain = off.run_covariance.copy(), off.run_stacked_gain
            self._pending = off.run_next_gain
        return True

    def _gain_step(self, positions: NDArray, transition: NDArray, gain: NDArray) -> None:
        """Per channel ``x⁻ = F x``, ``x = x⁻ + k (y − x⁻₀)`` with ``transition = Fᵀ`` and the
        gains' per-channel columns (the converged gain's: the steady step)."""
        x = self._states
        x[:] = x @ transition
        x += (positions - x[:, 0])[:, None] * gain

    def _off_nominal_steps(self, period: float) -> OffNominal:
        """filterpy's predict/update arithmetic (Joseph form) at ``period`` from the nominal
        steady state's posterior and from ``period``'s own steady state (Riccati), each
        followed by the step at the nominal period."""
        f, order = self.filter, self.order
        F1, Q1 = chain_discretization(order, period)
        F, Q = np.zeros_like(f.F), np.zeros_like(f.Q)
        F[self._block] = np.tile(F1.ravel(), self.channels)
        Q[self._block] = np.outer(self.intensity, Q1.ravel()).ravel()
        gap_gain, gap_covariance = _kalman_update(F, Q, f.H, f.R, self._steady[2])
        _, run_gain, run_covariance = self._steady_state(period)
        return OffNominal(
            F1.T.copy(),
            self._columns(gap_gain),
            gap_covariance,
            self._columns(_kalman_update(f.F, f.Q, f.H, f.R, gap_covariance)[0]),
            self._columns(run_gain),
            run_gain,
            run_covariance,
            self._columns(_kalman_update(f.F, f.Q, f.H, f.R, run_covariance)[0]),
        )

    def _columns(self, gain: NDArray) -> NDArray:
        """Each channel's column of a stacked block-diagonal gain (``channels × order``)."""
        blocks = gain.reshape(self.channels, self.order, self.channels)
        return np.einsum("cjc->cj", blocks).copy()

    def _full_step(self, positions: NDArray) -> None:
        """filterpy's predict and update; the gain is frozen once the posterior covariance
        stopped changing (:data:`CONVERGED`), or at once at the period of the steady state
        the filter left for a gap."""
        f = self.filter
        before = f.P
        f.predict()
        f.update(positions)
        self._states = f.x.reshape(self.channels, self.order)  # filterpy made a new x
        if self._back_to_steady_state():
            return
        converged = np.all(np.abs(f.P - before) <= CONVERGED * np.abs(f.P))  # entry by entry
        if self.steady_state and converged:
            self._steady = (self.period, f.K.copy(), f.P.copy())
            self._freeze(f.K)

    def _steady_state(self, period: float) -> tuple[float, NDArray, NDArray]:
        """``(period, K, P⁺)`` of the stacked filter's steady state (:func:`steady_state` per
        channel, block diagonal), known before the recursion converges: lost samples every
        few cycles would keep it from converging."""
        f, order = self.filter, self.order
        gain, covariance = np.zeros((f.dim_x, f.dim_z)), np.zeros((f.dim_x, f.dim_x))
        for c, (q, r) in enumerate(zip(self.intensity, np.diag(f.R), strict=True)):
            block = slice(c * order, (c + 1) * order)
            gain[block, c], covariance[block, block] = steady_state(order, q, r, period)
        return period, gain, covariance

    def _back_to_steady_state(self) -> bool:
        """After the exact step over a gap and one at the period: take the steady state of
        the period again (covariance and gain)."""
        steady, f = self._steady, self.filter
        if not self._gap or steady is None or abs(steady[0] - self.period) > PERIOD_RESOLUTION:
            return False
        f.P = steady[2].copy()
        self._freeze(steady[1])
        self._gap = False
        return True

    def _freeze(self, gain: NDArray) -> None:
        """Go on with the converged ``gain`` (:meth:`_gain_step`)."""
        self.converged_gain = gain.copy()
        self._steady_gain = self._columns(gain)

    @property
    def gain(self) -> NDArray:
        """The gain ``K`` of the last update (``order·channels × channels``)."""
        return self.filter.K if self.converged_gain is None else self.converged_gain


def steady_state(
    order: int, intensity: float, measurement_variance: float, period: float
) -> tuple[NDArray, NDArray]:
    """Steady state of one channel ``(k, P⁺)``: gain and posterior covariance, from the
    discrete algebraic Riccati equation (scipy's ``solve_discrete_are``)

    ``P⁻ = F P⁻ Fᵀ − F P⁻ Hᵀ (H P⁻ Hᵀ + R)⁻¹ H P⁻ Fᵀ + Q_d``, ``k = P⁻ Hᵀ (H P⁻ Hᵀ + R)⁻¹``,
    ``P⁺ = P⁻ − k H P⁻``.
    """
    F, Q1 = chain_discretization(order, period)
    H = np.zeros((1, order))
    H[0, 0] = 1.0
    prior = solve_discrete_are(F.T, H.T, intensity * Q1, np.array([[measurement_variance]]))
    gain = prior @ H.T / (H @ prior @ H.T + measurement_variance)
    return gain[:, 0], prior - gain @ H @ prior


def steady_state_gain(
    order: int, intensity: float, measurement_variance: float, period: float
) -> NDArray:
    """Steady-state Kalman gain of one channel (:func:`steady_state`)."""
    return steady_state(order, intensity, measurement_variance, period)[0]
