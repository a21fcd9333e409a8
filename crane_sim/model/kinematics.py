"""The crane's pose from its flat output: load position γ and rope direction e, vectorised over samples.

A point-mass load on a rope fixes the crane's pose through two things: where the load is, γ = Φ(q),
and which way the rope runs, e(q) (the hoist's axis in world axes, pointing from the suspension
point to the load). Together K(q) = [Φ(q); e(q)] is a map from the n = 5 coordinates onto a
5-dimensional manifold of R³ × S², regular away from the crane's singular poses, so

    K(q) = [γ; e]                       is solved for q by Newton (a consistent system: exact),
    J(q) q̇ = [γ̇; ė]                     gives q̇,
    J(q) q̈ = [γ̈; ë] − J̇(q, q̇) q̇          gives q̈          (J = ∂K/∂q, 6 × 5, full column rank)

by the implicit function theorem: exact derivatives, without any formula of a particular crane.
Of the three rows of e, the one along e's largest component is implied by |e| = 1 (ė ⟂ e), so
each solve is a square 5 × 5 one. K, J and J̇q̇ come from the forward kinematics of the chain in
numpy, for all samples at once: joint j with world axis a_j through its origin o_j moves a point
x of a later link by a_j × (x − o_j) per unit q̇_j (revolute) or a_j (prismatic), and a direction
d by a_j × d (revolute); J̇q̇ differentiates these with ȧ_j = ω_{j−1} × a_j.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pinocchio as pin

from crane_sim.errors import InfeasibleMotionError
from crane_sim.model.structure import joint_kind_and_axis

__all__ = ["RopeKinematics", "TrackedPoses", "cross_matrix"]

NEWTON_TOL = 1e-14
"""Newton stops when every update is below this, relative to (1 + |q_i|)."""
NEWTON_MAX_ITER = 30
SEEDS = 64
"""More targets than this at once: solve every k-th from scratch, the others from the nearest."""
START_MAX_ITER = 12
"""Newton from one of :meth:`RopeKinematics.find`'s starts: a start that has not converged by
then is in another pose's basin (another start is nearer)."""
LOST_STEP = 1e3
"""A Newton update this large (in m or rad) means the start is far off: Newton gives up on it."""
RESIDUAL_TOL = 1e-9
"""A solved pose must reproduce γ [m] and e to this (relative to 1 + |γ|)."""
BLOCK = 512
"""Samples solved together, each from a Taylor prediction off the previous block's last pose."""


Newton = Callable[[np.ndarray, np.ndarray, int], tuple[np.ndarray, np.ndarray] | None]
"""(target (6, N), guess (n, N), max_iter) -> (q, converged): the compiled twin of
:meth:`RopeKinematics.solve`, or None where it cannot solve (then numpy's Newton does)."""


@dataclass(frozen=True)
class TrackedPoses:
    """q, q̇, q̈ (n, N) in Pinocchio order along a flat-output trajectory."""

    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a × b of (N, 3) arrays (np.cross's axis handling costs more than the product)."""
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=1)


def _apply(columns: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Per-sample product (N, 3) of columns (N, 3, n) with rates v (n, N)."""
    return sum(columns[:, :, j] * v[j][:, None] for j in range(v.shape[0]))


def cross_matrix(a: np.ndarray) -> np.ndarray:
    """[a]×, the 3 × 3 matrix with [a]× b = a × b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _square_solve(jac: np.ndarray, rhs: np.ndarray, rope: np.ndarray) -> np.ndarray:
    """x (n, N) with J_k x_k = b_k per sample; jac (N, 6, n), rhs (6, N), rope e (3, N).

    The row of e's largest component is dropped (it follows from |e| = 1), leaving 5 × 5.
    """
    keep = np.ones((rhs.shape[1], 6), dtype=bool)
    keep[np.arange(rhs.shape[1]), 3 + np.argmax(np.abs(rope), axis=0)] = False
    count, n = jac.shape[0], jac.shape[2]
    square = jac[keep].reshape(count, 5, n)
    right = rhs.T[keep].reshape(count, 5, 1)
    try:
        return np.linalg.solve(square, right)[..., 0].T
    except np.linalg.LinAlgError:  # a singular pose among the samples: least squares there
        return (np.linalg.pinv(square) @ right)[..., 0].T


@dataclass(frozen=True)
class _Frames:
    """Joint frames along a chain for N poses: rotations (N, 3, 3), origins, positions, axes (N, 3)."""

    rotations: list[np.ndarray]
    origins: list[np.ndarray]
    positions: list[np.ndarray]
    axes: list[np.ndarray]


class _Chain:
    """Forward kinematics, Jacobians and J̇v of points and directions on a serial chain, in numpy."""

    def __init__(self, model: pin.Model) -> None:
        self.n = model.nv
        self.revolute, self.axes, self.skews = [], [], []
        self.placements = []
        for i in range(1, model.njoints):
            if model.parents[i] != i - 1 or model.joints[i].idx_v != i - 1:
                raise ValueError("the crane's joints must form one chain, one coordinate each")
            kind, axis = joint_kind_and_axis(model.joints[i])
            self.revolute.append(kind == "revolute")
            self.axes.append(axis)
            self.skews.append(cross_matrix(axis))
            placement = model.jointPlacements[i]
            self.placements.append((placement.rotation.copy(), placement.translation.copy()))

    def frames(self, q: np.ndarray) -> _Frames:
        count = q.shape[1]
        rot = np.broadcast_to(np.eye(3), (count, 3, 3))
        pos = np.zeros((count, 3))
        out = _Frames([], [], [], [])
        for i in range(self.n):
            rot_placement, trans_placement = self.placements[i]
            origin = pos + rot @ trans_placement
            if not np.array_equal(rot_placement, np.eye(3)):
                rot = rot @ rot_placement
            axis = rot @ self.axes[i]
            if self.revolute[i]:
                skew = rot @ self.skews[i]
                sin, cos = np.sin(q[i])[:, None, None], np.cos(q[i])[:, None, None]
                rot = rot + sin * skew + (1.0 - cos) * (skew @ self.skews[i])
                pos = origin
            else:
                pos = origin + axis * q[i][:, None]
            out.rotations.append(rot)
            out.origins.append(origin)
            out.positions.append(pos)
            out.axes.append(axis)
        return out

    def point_columns(self, frames: _Frames, x: np.ndarray, last: int) -> np.ndarray:
        """∂x/∂q (N, 3, n) of a point x (N, 3) moving with joint frame ``last``."""
        cols = np.zeros((x.shape[0], 3, self.n))
        for j in range(last + 1):
            a = frames.axes[j]
            cols[:, :, j] = _cross(a, x - frames.origins[j]) if self.revolute[j] else a
        return cols

    def direction_columns(self, frames: _Frames, d: np.ndarray, last: int) -> np.ndarray:
        """∂d/∂q (N, 3, n) of a direction d (N, 3) turning with joint frame ``last``."""
        cols = np.zeros((d.shape[0], 3, self.n))
        for j in range(last + 1):
            if self.revolute[j]:
                cols[:, :, j] = _cross(frames.axes[j], d)
        return cols

    def _axis_rates(
        self, frames: _Frames, v: np.ndarray
    ) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """ȧ_j = ω_{j−1} × a_j and ω_j (angular velocity of frame j), each (N, 3)."""
        omega = np.zeros_like(frames.axes[0])
        axis_rates, omegas = [], []
        for j in range(self.n):
            axis_rates.append(_cross(omega, frames.axes[j]))
            if self.revolute[j]:
                omega = omega + frames.axes[j] * v[j][:, None]
            omegas.append(omega)
        return axis_rates, omegas

    def point_bias(self, frames: _Frames, x: np.ndarray, last: int, v: np.ndarray) -> np.ndarray:
        """J̇v (N, 3) of the point x moving with joint frame ``last``: its acceleration at q̈ = 0."""
        axis_rates, _ = self._axis_rates(frames, v)
        velocity = _apply(self.point_columns(frames, x, last), v)
        bias = np.zeros_like(x)
        for j in range(last + 1):
            if self.revolute[j]:
                origin_velocity = _apply(
                    self.point_columns(frames, frames.origins[j], j - 1), v
                ) if j > 0 else np.zeros_like(x)  # fmt: skip
                term = _cross(axis_rates[j], x - frames.origins[j]) + _cross(
                    frames.axes[j], velocity - origin_velocity
                )
            else:
                term = axis_rates[j]
            bias += term * v[j][:, None]
        return bias

    def direction_bias(
        self, frames: _Frames, d: np.ndarray, last: int, v: np.ndarray
    ) -> np.ndarray:
        """J̇v (N, 3) of the direction d turning with joint frame ``last``."""
        axis_rates, omegas = self._axis_rates(frames, v)
        rate = _cross(omegas[last], d)
        bias = np.zeros_like(d)
        for j in range(last + 1):
            if self.revolute[j]:
                term = _cross(axis_rates[j], d) + _cross(frames.axes[j], rate)
                bias += term * v[j][:, None]
        return bias


class RopeKinematics:
    """K(q) = [Φ(q); e(q)], its Jacobian and J̇q̇ for a crane's pin.Model, and the poses solving K = k.

    Args:
        model: the crane's pin.Model (Pinocchio coordinate order throughout).
        load_frame: name of the load's frame (the output point).
        hoist: name of the hoist joint (its axis is the rope direction e).
        carriers: names of the carrier joints (their ranges seed the search for a pose).
    """

    def __init__(
        self, model: pin.Model, load_frame: str, hoist: str, carriers: tuple[str, ...]
    ) -> None:
        self.model = model
        self._chain = _Chain(model)
        self._hoist = model.joints[model.getJointId(hoist)].idx_v
        self._carriers = tuple(model.joints[model.getJointId(c)].idx_v for c in carriers)
        self._revolute = [i for i in range(model.nv) if self._chain.revolute[i]]
        frame = model.frames[model.getFrameId(load_frame)]
        self._load = (frame.parentJoint - 1, frame.placement.translation.copy())
        self._rope_axis = joint_kind_and_axis(model.joints[self._hoist + 1])[1]
        # the joint limits as columns (n, 1), read once: pin.Model hands out a copy per access
        self._lower = np.asarray(model.lowerPositionLimit, dtype=float)[:, None]
        self._upper = np.asarray(model.upperPositionLimit, dtype=float)[:, None]

    def _load_and_rope(self, frames: _Frames) -> tuple[np.ndarray, np.ndarray]:
        joint, local = self._load
        load = frames.positions[joint] + frames.rotations[joint] @ local
        rope = frames.rotations[self._hoist] @ self._rope_axis
        return load, rope

    def pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """K (6, N) and J (N, 6, n) at the poses q (n, N)."""
        chain = self._chain
        frames = chain.frames(q)
        load, rope = self._load_and_rope(frames)
        jac = np.concatenate(
            [
                chain.point_columns(frames, load, self._load[0]),
                chain.direction_columns(frames, rope, self._hoist),
            ],
            axis=1,
        )
        return np.vstack([load.T, rope.T]), jac

    def bias(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """J̇(q, v) v (6, N): K̈ at zero q̈."""
        chain = self._chain
        frames = chain.frames(q)
        load, rope = self._load_and_rope(frames)
        return np.vstack(
            [
                chain.point_bias(frames, load, self._load[0], v).T,
                chain.direction_bias(frames, rope, self._hoist, v).T,
            ]
        )

    # -- solving K(q) = k --------------------------------------------------------------------------
    def solve(
        self, target: np.ndarray, guess: np.ndarray, max_iter: int = NEWTON_MAX_ITER
    ) -> tuple[np.ndarray, np.ndarray]:
        """Newton from ``guess`` (n, N) to K(q) = ``target`` (6, N); (q, converged mask)."""
        q = np.array(guess, dtype=float, copy=True)
        active = np.ones(q.shape[1], dtype=bool)
        for _ in range(max_iter):
            idx = np.flatnonzero(active)
            if idx.size == 0:
                break
            value, jac = self.pose(q[:, idx])
            step = _square_solve(jac, value - target[:, idx], target[3:, idx])
            q[:, idx] -= step
            small = np.all(np.abs(step) <= NEWTON_TOL * (1.0 + np.abs(q[:, idx])), axis=0)
            lost = ~np.isfinite(step).all(axis=0) | (np.abs(step).max(axis=0) > LOST_STEP)
            active[idx[small | lost]] = False
        value, _ = self.pose(q)
        scale = 1.0 + np.linalg.norm(target[:3], axis=0)
        error = np.linalg.norm(value - target, axis=0)
        return q, np.isfinite(error) & (error <= RESIDUAL_TOL * scale)

    def _grid(self, angles: int, positions: int) -> np.ndarray:
        """Starts (n, S): the carriers over their ranges (``angles`` per turn of a revolute one,
        ``positions`` along a prismatic one), the hoist mid-range, the rope straight down."""
        model = self.model
        lower, upper = self._lower[:, 0], self._upper[:, 0]
        start = 0.5 * (lower + upper)
        start[[i for i in range(model.nv) if i not in (*self._carriers, self._hoist)]] = 0.0
        grids = []
        for i in self._carriers:
            if self._chain.revolute[i]:  # the middle of each of ``angles`` sectors of a turn
                sectors = -np.pi + (np.arange(angles) + 0.5) * (2.0 * np.pi / angles)
                grids.append(np.clip(start[i] + sectors, lower[i], upper[i]))
            elif positions == 1:
                grids.append(np.array([start[i]]))
            else:
                grids.append(np.linspace(lower[i], upper[i], positions))
        mesh = np.meshgrid(*grids, indexing="ij")
        starts = np.repeat(start[:, None], mesh[0].size, axis=1)
        for i, values in zip(self._carriers, mesh, strict=True):
            starts[i] = values.ravel()
        return starts

    @cached_property
    def _first_starts(self) -> np.ndarray:
        """The starts every :meth:`find` tries: four per turn of a revolute carrier."""
        return self._grid(4, 1)

    @cached_property
    def _starts(self) -> np.ndarray:
        """The starts of :meth:`find` where the first ones fail: a finer grid over the ranges."""
        return self._grid(8, 5)

    def _canonical(self, q: np.ndarray) -> np.ndarray:
        """Revolute coordinates turned by whole turns to lie nearest the middle of their range."""
        middle = 0.5 * (self._lower + self._upper)
        out = q.copy()
        turns = np.round((q[self._revolute] - middle[self._revolute]) / (2.0 * np.pi))
        out[self._revolute] -= 2.0 * np.pi * turns
        return out

    def find(
        self, target: np.ndarray, what: str, time: float = 0.0, newton: Newton | None = None
    ) -> np.ndarray:
        """The pose with K(q) = ``target`` nearest the middle of the joint ranges.

        ``target`` is (6,) or (6, N) (then each column on its own, vectorised); returns (n,) or
        (n, N). Newton from a few starts (the rope straight down, four per turn of a revolute
        carrier), the angles then turned by whole turns towards the middle of their ranges; among
        the converged poses the one inside the limits (least outside them) nearest the middle of
        the ranges wins. Where none is inside the limits, a finer grid of starts is tried. Of many
        targets (a path's samples) only :data:`SEEDS` are solved so, the others from the pose of
        the seed before them (and from scratch where that does not land inside the limits).
        ``newton`` replaces :meth:`solve` where it can (its compiled twin: the same iterations).

        Raises:
            InfeasibleMotionError: no start converges (``what`` names the sample; the error's
                time is ``time`` for one target, None for many).
        """
        targets = np.asarray(target, dtype=float).reshape(6, -1)
        count = targets.shape[1]

        def solve(goal: np.ndarray, guess: np.ndarray, max_iter: int) -> tuple[np.ndarray, ...]:
            compiled = None if newton is None else newton(goal, guess, max_iter)
            return self.solve(goal, guess, max_iter) if compiled is None else compiled

        if count > SEEDS:  # many targets (a path's samples): seed a few, start the rest from them
            every = -(-count // SEEDS)
            seeds = self._find_columns(targets[:, ::every], solve)
            q, ok = solve(targets, seeds[:, np.arange(count) // every], START_MAX_ITER)
            q = self._canonical(q)
            again = np.flatnonzero(~(ok & self.inside(q) & np.isfinite(q).all(axis=0)))
            if again.size:
                q[:, again] = self._find_columns(targets[:, again], solve)
        else:
            q = self._find_columns(targets, solve)
        lost = np.flatnonzero(~np.isfinite(q).all(axis=0))
        if lost.size:
            missed = targets[:, lost[0]]
            raise InfeasibleMotionError(
                f"no crane pose at {what}: none puts the load at "
                f"{np.round(missed[:3], 6).tolist()} m with the rope along "
                f"{np.round(missed[3:], 6).tolist()} (a singular pose of the crane?)",
                time=time if count == 1 else None,  # of many targets the time is not known here
            )
        return q[:, 0] if np.ndim(target) == 1 else q

    def _find_columns(self, targets: np.ndarray, solve: Newton) -> np.ndarray:
        """:meth:`find` for each column of ``targets`` (6, M) on its own; NaN where none fits."""
        q = self._best(targets, self._first_starts, solve)
        again = np.flatnonzero(~(np.isfinite(q).all(axis=0) & self.inside(q)))
        if again.size:
            q[:, again] = self._best(targets[:, again], self._starts, solve)
        return q

    def _best(self, targets: np.ndarray, starts: np.ndarray, solve: Newton) -> np.ndarray:
        """For each column of ``targets`` (6, M), Newton (``solve``) from every start (n, S); the
        converged pose inside the limits (least outside) nearest the middle of the ranges, NaN if
        none."""
        count, tries = targets.shape[1], starts.shape[1]
        q, ok = solve(
            np.repeat(targets, tries, axis=1), np.tile(starts, (1, count)), START_MAX_ITER
        )
        q = self._canonical(q)
        lower, upper = self._lower, self._upper
        span = upper - lower
        outside = (np.maximum(lower - q, 0) + np.maximum(q - upper, 0)) / span
        distance = np.abs(q - 0.5 * (lower + upper)) / span
        score = np.where(ok, 0.0, np.inf) + 1e6 * outside.sum(axis=0) + distance.sum(axis=0)
        score = score.reshape(count, tries)
        best = np.argmin(score, axis=1)
        chosen = q.reshape(-1, count, tries)[:, np.arange(count), best]
        chosen[:, ~np.isfinite(score[np.arange(count), best])] = np.nan
        return chosen

    def derivatives(
        self, q: np.ndarray, rates: np.ndarray, accelerations: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """q̇, q̈ (n, N) from K̇ = ``rates`` and K̈ = ``accelerations`` (6, N) at the poses q."""
        value, jac = self.pose(q)
        dq = _square_solve(jac, rates, value[3:])
        ddq = _square_solve(jac, accelerations - self.bias(q, dq), value[3:])
        return dq, ddq

    def inside(self, q: np.ndarray) -> np.ndarray:
        """Which poses q (n, N) keep every coordinate within its joint limits."""
        return np.all((q >= self._lower) & (q <= self._upper), axis=0)

    def all_inside(self, q: np.ndarray) -> bool:
        """Whether every pose q (n, N) keeps every coordinate within its joint limits (False
        where one is NaN): each coordinate's extremes against its limits."""
        return bool(
            np.all(q.min(axis=1) >= self._lower[:, 0])
            and np.all(q.max(axis=1) <= self._upper[:, 0])
        )

    def track(
        self,
        t: np.ndarray,
        target: np.ndarray,
        rates: np.ndarray,
        accelerations: np.ndarray,
        start: np.ndarray,
    ) -> TrackedPoses:
        """Poses q(t_k) with K = ``target`` (6, N), and their rates, continuing from ``start``.

        Samples are solved in blocks, each from the Taylor prediction q + q̇ Δt + q̈ Δt²/2 of the
        previous block's last pose. A sample whose pose leaves the joint limits is solved again
        from scratch (:meth:`find`), since a poor prediction may have led Newton to another
        branch (the rotary trolley on the far side of the tower); once a pose outside the limits
        is confirmed the path is out of reach and the poses are kept as Newton finds them (the
        feasibility checks report it). Revolute coordinates are unwrapped along the samples
        (φ runs on continuously). ``start`` is the pose at t_0.

        Raises:
            InfeasibleMotionError: naming the first time at which no pose fits.
        """
        n, count = self.model.nv, t.size
        q, dq, ddq = np.empty((n, count)), np.empty((n, count)), np.empty((n, count))
        last = np.asarray(start, dtype=float)
        rate, acc = self.derivatives(last[:, None], rates[:, :1], accelerations[:, :1])
        last_rate, last_acc, last_t = rate[:, 0], acc[:, 0], t[0]
        confirmed_outside = False
        for begin in range(0, count, BLOCK):
            span = slice(begin, min(count, begin + BLOCK))
            step = t[span] - last_t
            guess = last[:, None] + last_rate[:, None] * step + 0.5 * last_acc[:, None] * step**2
            block, ok = self.solve(target[:, span], guess)
            inside = self.inside(block)
            for k in np.flatnonzero(~ok | ~inside):
                if ok[k] and confirmed_outside:
                    continue
                when = f"t = {t[span][k]:.4g} s"
                block[:, k] = self.find(target[:, span][:, k], when, float(t[span][k]))
                confirmed_outside = confirmed_outside or not self.inside(block[:, k : k + 1])[0]
            block[self._revolute] = np.unwrap(
                np.hstack([last[self._revolute, None], block[self._revolute]]), axis=1
            )[:, 1:]
            q[:, span] = block
            dq[:, span], ddq[:, span] = self.derivatives(
                block, rates[:, span], accelerations[:, span]
            )
            end = span.stop - 1
            last, last_rate, last_acc, last_t = q[:, end], dq[:, end], ddq[:, end], t[end]
        return TrackedPoses(q=q, dq=dq, ddq=ddq)
