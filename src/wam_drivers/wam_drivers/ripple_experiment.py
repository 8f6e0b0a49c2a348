"""The experiments of the ripple identification (thesis §C.1), cycle by cycle, without ROS.

A :class:`RippleExperiment` is the controller of one motor's identification: each cycle it
takes the joint angles and applied joint torques the driver reports and returns the joint
torque command. All control is in motor space (``m = j2mp · q``, ``τ = mt2jt · u``) on top of
the model's gravity ``g_m = j2mt · g(q)``: the motor under test does what its method needs,
the other three are held by a PD (§C.1 step 2: "the positions of other three motors are
forced to be kept fixed"). The PD gains follow from the motor-space inertia
``(m2jpᵀ H m2jp)ᵢᵢ`` and a closed-loop frequency.

* ``table`` (Barrett): at each load pose, the motor steps through ``positions`` equally spaced
  positions over one revolution forward, then back; at each it settles under the PD and the
  mean holding torque beyond gravity, the mean current and the mean angle are recorded
  (:func:`wam_drivers.ripple.hold_curve`).
* ``iterative`` (the thesis): at each load pose, per iteration, the motor is driven open loop
  with ``+torque`` then ``−torque`` (plus gravity, minus the compensation so far) for
  ``revolutions`` turns, then stopped by the PD (``torque`` is raised by half until friction
  no longer stalls the motor within ``run_time``: M2 and M3 each move two joints); after each
  iteration the residual ripple is identified (:func:`wam_drivers.ripple.acceleration_curve`) and a
  ``fraction`` of it fed forward (step 5).

Only the driver's measurements are used: encoder-derived joint angles and the applied
torques of ``wam/joint_states`` (no simulator ground truth).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from wam_description.model import WamModel
from wam_description.rejections import InputError
from wam_description.transmission import Transmission
from wam_drivers import ripple
from wam_drivers.poses import minimum_jerk

TORQUE_STEPS = 8  # iterative: trials of the constant torque, each 1.5 times the last


@dataclass(frozen=True)
class ExperimentSettings:
    """What to run; times in s, torques in N·m at the motor, angles in rad."""

    method: str = "table"
    positions: int = 96  # table: hold positions per revolution (harmonics < positions / 2)
    step_time: float = 0.03  # table: move between positions
    settle_time: float = 0.05  # table: wait before averaging
    average_time: float = 0.05  # table: averaging window
    torque: float = 0.012  # iterative: constant motor torque beyond gravity
    revolutions: float = 3.0  # iterative: turns per run
    run_time: float = 3.0  # iterative: longest run
    stop_time: float = 0.3  # iterative: PD hold after a run
    iterations: int = 3  # iterative: runs of step 2-5 per load
    fraction: float = 0.5  # iterative: fraction of the residual fed forward
    velocity_sigma: float = 3.0  # iterative: Gaussian of step 3 (samples)
    trend_sigma: float = 60.0  # iterative: slow part removed (samples)
    harmonics: int = 32  # both: harmonics per revolution kept in the curve
    move_time: float = 1.0  # to each load pose
    bandwidth: float = 60.0  # rad/s: closed-loop frequency of the holding PD
    velocity_cutoff: float = 180.0  # rad/s: low-pass of the differenced motor angles

    def check(self) -> None:
        if self.method not in ripple.METHODS:
            raise InputError(f"method {self.method!r}, expected one of {ripple.METHODS}")
        positive = {
            k: v
            for k, v in vars(self).items()
            if k != "method" and not (isinstance(v, str) or v > 0)
        }
        if positive:
            raise InputError(f"settings must be > 0: {positive}")
        if not 0.0 < self.fraction <= 1.0:
            raise InputError(f"fraction {self.fraction} outside (0, 1]")


class MotorSpacePD:
    """``u = g_m(q) + Kp (m_d − m) − Kd ṁ̂`` per motor; ``ṁ̂`` low-passed differences."""

    def __init__(self, model: WamModel, transmission: Transmission, settings: ExperimentSettings):
        self.model, self.tr = model, transmission
        self.data = model.create_data()
        self.settings = settings
        self.kp = self.kd = np.zeros(4)
        self.velocity = np.zeros(4)
        self._m: NDArray | None = None
        self._t = 0.0

    def tune(self, q: NDArray) -> NDArray:
        """Gains for the pose ``q``; returns the motor-space inertia diagonal."""
        m2jp = self.tr.m2jp
        inertia = np.diag(m2jp.T @ self.model.mass_matrix(q, self.data) @ m2jp).copy()
        w = self.settings.bandwidth
        self.kp, self.kd = inertia * w * w, 2.0 * inertia * w
        return inertia

    def observe(self, t: float, m: NDArray) -> None:
        if self._m is not None and t > self._t:
            dt = t - self._t
            alpha = 1.0 - math.exp(-self.settings.velocity_cutoff * dt)
            self.velocity += alpha * ((m - self._m) / dt - self.velocity)
        self._m, self._t = m.copy(), t

    def gravity(self, q: NDArray) -> NDArray:
        return self.tr.motor_torques(self.model.gravity_torque(q, self.data))

    def torques(self, q: NDArray, m: NDArray, m_d: NDArray, v_d: NDArray) -> NDArray:
        return self.gravity(q) + self.kp * (m_d - m) + self.kd * (v_d - self.velocity)


class RippleExperiment:
    """One motor's identification by one method at the given load poses."""

    def __init__(
        self,
        model: WamModel,
        transmission: Transmission,
        motor: int,
        poses: NDArray,
        settings: ExperimentSettings,
        progress: Callable[[str], None] = print,
    ) -> None:
        settings.check()
        if motor not in range(4):
            raise InputError(f"motor index {motor} outside 0..3")
        self.poses = np.atleast_2d(np.asarray(poses, dtype=float))
        for pose in self.poses:
            if pose.shape != (4,) or not model.within_limits(pose, 0.2):
                raise InputError(f"pose {pose.tolist()} is not 0.2 rad inside the joint limits")
        self.model, self.tr, self.motor, self.settings = model, transmission, motor, settings
        turns = 1.0 if settings.method == "table" else settings.revolutions
        sweep = transmission.m2jp[:, motor] * (2.0 * math.pi * turns)
        for pose in self.poses:
            for end in (pose + sweep, pose - sweep):
                if not model.within_limits(end, 0.05):
                    raise InputError(
                        f"M{motor + 1}: {turns} revolutions from pose {pose.tolist()} reach "
                        f"{np.round(end, 3).tolist()}, not 0.05 rad inside the joint limits"
                    )
        self.pd = MotorSpacePD(model, transmission, settings)
        self.progress = progress
        self.n = transmission.counts_per_revolution
        self.curves: list[ripple.RippleCurve] = []  # one per pose, final
        self.residuals: list[list[float]] = []  # iterative: RMS residual per pose, iteration
        self.torques: list[float] = []  # iterative: the constant torque used per pose
        self.done = False
        self._script: Iterator[None] | None = None
        self._t = 0.0
        self._q = self._m = self._effort = np.zeros(4)
        self._command = np.zeros(4)
        self._last_target = np.zeros(4)  # motor angles last held

    # --- the cycle -------------------------------------------------------------------------
    def step(self, t: float, q: NDArray, effort: NDArray) -> NDArray:
        """Joint torques (N·m) for cycle k: ``q`` the joint angles at t_k, ``effort`` the joint
        torques applied over the cycle before."""
        self._t, self._q, self._effort = t, q, effort
        self._m = self.tr.motor_positions(q)
        self.pd.observe(t, self._m)
        if self._script is None:
            self._script = self._run()
        if not self.done:
            try:
                next(self._script)
            except StopIteration:
                self.done = True
        return self._command

    def _hold(self, m_d: NDArray, v_d: NDArray | None = None) -> None:
        u = self.pd.torques(self._q, self._m, m_d, np.zeros(4) if v_d is None else v_d)
        self._command = self._limited(u)

    def _limited(self, u: NDArray) -> NDArray:
        limit = self.tr.motor_torque_limit
        return self.tr.joint_torques(np.clip(u, -limit, limit))

    # --- scripts (generators: one yield per cycle) -------------------------------------------
    def _run(self) -> Iterator[None]:
        for p, pose in enumerate(self.poses):
            yield from self._move_to(pose)
            inertia = self.pd.tune(pose)[self.motor]
            self.progress(
                f"M{self.motor + 1} pose {p + 1}/{len(self.poses)} {pose.tolist()}: "
                f"{self.settings.method} method, motor inertia {inertia:.3g} kg·m²"
            )
            if self.settings.method == "table":
                self.curves.append((yield from self._table(pose)))
            else:
                self.curves.append((yield from self._iterative(pose, inertia)))

    def _move_to(self, pose: NDArray) -> Iterator[None]:
        self.pd.tune(self._q)
        start, goal = self._m.copy(), self.tr.motor_positions(pose)
        t0 = self._t
        duration = self.settings.move_time
        while self._t - t0 < duration + 0.2:
            s, rate = minimum_jerk((self._t - t0) / duration)
            self._hold(start + s * (goal - start), rate / duration * (goal - start))
            yield
        self._last_target = goal

    def _table(self, pose: NDArray) -> Iterator[ripple.RippleCurve]:
        s, i = self.settings, self.motor
        base = self.tr.motor_positions(pose)
        steps = 2.0 * math.pi / s.positions
        order = list(range(s.positions + 1))
        directions = []
        for name, sequence in (("forward", order), ("reverse", order[::-1])):
            angles, holds, currents = [], [], []
            for j in sequence:
                target = base.copy()
                target[i] += j * steps
                yield from self._step_to(target)
                a, u, c = yield from self._average(target)
                angles.append(a), holds.append(u), currents.append(c)
            self.progress(f"  {name}: {len(angles)} positions held")
            directions.append((np.array(angles), np.array(holds), np.array(currents)))
        resolvable = min(s.harmonics, s.positions // 2 - 1)  # what the holds can resolve
        return ripple.hold_curve(directions, self.n, resolvable)

    def _step_to(self, target: NDArray) -> Iterator[None]:
        start, t0, duration = self._last_target.copy(), self._t, self.settings.step_time
        while self._t - t0 < duration + self.settings.settle_time:
            s, rate = minimum_jerk((self._t - t0) / duration)
            self._hold(start + s * (target - start), rate / duration * (target - start))
            self._last_target = target
            yield

    def _average(self, target: NDArray) -> Iterator[tuple[float, float, float]]:
        i, t0 = self.motor, self._t
        angles, holds, currents = [], [], []
        while self._t - t0 < self.settings.average_time:
            self._hold(target)
            yield
            applied = self.tr.motor_torques(self._effort)  # over the cycle just ended
            angles.append(self._m[i])
            holds.append(applied[i] - self.pd.gravity(self._q)[i])
            currents.append(applied[i] / self.tr.torque_constant)
        return float(np.mean(angles)), float(np.mean(holds)), float(np.mean(currents))

    def _iterative(self, pose: NDArray, inertia: float) -> Iterator[ripple.RippleCurve]:
        s = self.settings
        compensation = np.zeros(self.n)
        residuals: list[float] = []
        self.residuals.append(residuals)
        torque = yield from self._constant_torque(pose)
        self.torques.append(torque)
        curve = None
        for k in range(s.iterations):
            runs = []
            for sign in (1.0, -1.0):
                run = yield from self._open_loop(sign * torque, compensation)
                yield from self._stop()
                if run is None:
                    raise InputError(f"M{self.motor + 1} stalled with {sign * torque:.4g} N·m")
                runs.append(run)
            curve = ripple.acceleration_curve(
                runs, inertia, self.n, s.velocity_sigma, s.trend_sigma, s.harmonics
            )
            residuals.append(ripple.rms(curve.ripple))
            compensation = ripple.iterate_curve(compensation, curve, s.fraction)
            self.progress(
                f"  iteration {k + 1}/{s.iterations}: residual ripple RMS "
                f"{residuals[-1] * 1e3:.3f} mN·m (compensation RMS "
                f"{ripple.rms(compensation) * 1e3:.3f} mN·m)"
            )
            self._last_target = self._m.copy()
        return ripple.RippleCurve(compensation, curve.current)

    def _constant_torque(self, pose: NDArray) -> Iterator[float]:
        """The constant torque of step 2: ``settings.torque``, raised by half while friction
        stalls the motor (a trial run, the arm moved back to the pose after each stall)."""
        torque = self.settings.torque
        for _ in range(TORQUE_STEPS):
            run = yield from self._open_loop(torque, np.zeros(self.n))
            yield from self._stop()
            yield from self._move_to(pose)
            self.pd.tune(pose)
            if run is not None:
                return torque
            self.progress(f"  M{self.motor + 1} stalled with {torque:.4g} N·m: raised by half")
            torque *= 1.5
        raise InputError(f"M{self.motor + 1} still stalls with {torque / 1.5:.4g} N·m")

    def _open_loop(
        self, torque: float, compensation: NDArray
    ) -> Iterator[tuple[NDArray, NDArray, NDArray] | None]:
        """Step 2: motor i driven by ``torque`` beyond gravity, minus the compensation, for
        ``revolutions`` turns; None if it has not turned them within ``run_time`` (stalled)."""
        s, i = self.settings, self.motor
        held = self._m.copy()
        start, t0 = self._m[i], self._t
        times, angles, currents = [], [], []
        turn = 2.0 * math.pi * s.revolutions
        while abs(self._m[i] - start) < turn:
            if self._t - t0 >= s.run_time:
                return None
            u = self.pd.torques(self._q, self._m, held, np.zeros(4))
            index = math.floor(self._m[i] * self.n / (2.0 * math.pi)) % self.n
            u[i] = self.pd.gravity(self._q)[i] + torque - compensation[index]
            self._command = self._limited(u)
            yield
            times.append(self._t)
            angles.append(self._m[i])
            currents.append(self.tr.motor_torques(self._effort)[i] / self.tr.torque_constant)
        return np.array(times), np.array(angles), np.array(currents)

    def _stop(self) -> Iterator[None]:
        target, t0 = self._m.copy(), self._t
        while self._t - t0 < self.settings.stop_time:
            self._hold(target)
            yield
