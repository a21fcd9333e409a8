"""Is a computed crane motion physically possible? Checks shared by every solver.

A motion is rejected, at the first offending time, when the rope would have to push (tension <= 0:
slack rope), the load is at or above its suspension point (rope length <= 0), or a coordinate
leaves the URDF's joint limits (the load is out of reach: a carrier off its track, the rope too
long or too short, a swing angle at its limit, e.g. the rotary crane's θ2 = ±90° singularity).
"""

from __future__ import annotations

import numpy as np

from crane_sim.errors import InfeasibleMotionError
from crane_sim.model.crane import CraneModel


def check_tension(t: np.ndarray, tension: np.ndarray) -> None:
    """Raise InfeasibleMotionError at the first non-finite or non-positive rope tension."""
    bad = np.flatnonzero(~np.isfinite(tension))
    if bad.size:
        i = bad[0]
        raise InfeasibleMotionError(
            f"non-finite rope tension at t = {t[i]:.4g} s", time=float(t[i])
        )
    slack = np.flatnonzero(~(tension > 0))
    if slack.size:
        i = slack[0]
        raise InfeasibleMotionError(
            f"slack rope at t = {t[i]:.4g} s: the required rope tension is {tension[i]:.4g} N "
            "(the load would have to fall faster than gravity)",
            time=float(t[i]),
        )


def check_motion(crane: CraneModel, t: np.ndarray, q: np.ndarray, tension: np.ndarray) -> None:
    """Raise InfeasibleMotionError naming the first time and reason the motion is impossible.

    ``q`` are the crane-order coordinates (5, N) and ``tension`` the signed rope tension (N,).
    """
    if not np.all(np.isfinite(q)):
        i = int(np.flatnonzero(~np.isfinite(q).all(axis=0))[0])
        raise InfeasibleMotionError(f"non-finite crane state at t = {t[i]:.4g} s", time=float(t[i]))
    check_tension(t, tension)
    rope = crane.rope_length(q)
    above = np.flatnonzero(rope <= 0)
    if above.size:
        i = above[0]
        raise InfeasibleMotionError(
            f"load above its suspension point at t = {t[i]:.4g} s: the rope would be "
            f"{rope[i]:.4g} m long",
            time=float(t[i]),
        )
    if crane.kinematics.all_inside(crane.to_pin(q)):
        return
    model = crane.system.model
    lower = crane.to_paper(model.lowerPositionLimit)
    upper = crane.to_paper(model.upperPositionLimit)
    outside = (q < lower[:, None]) | (q > upper[:, None])
    if outside.any():
        coord, i = np.argwhere(outside.T)[0][::-1]
        name = crane.coordinate_names[coord]
        raise InfeasibleMotionError(
            f"load out of reach at t = {t[i]:.4g} s: {name} = {q[coord, i]:.4g} is outside its "
            f"joint limits [{lower[coord]:.4g}, {upper[coord]:.4g}] in {crane.urdf.name}",
            time=float(t[i]),
        )
