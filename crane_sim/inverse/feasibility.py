"""Is a computed crane motion physically possible? Checks shared by every solver.

A motion is rejected, at the first offending time, when the load is at or above the girder plane,
the rope would have to push (tension <= 0: slack rope), or a coordinate leaves the URDF's joint
limits (the load is out of reach: trolley off the girder, rope too long or too short, swing
angles at the θ2 = ±90° singularity).
"""

from __future__ import annotations

import numpy as np

from crane_sim.errors import InfeasibleMotionError
from crane_sim.model.crane import PAPER_COORDINATES, CraneModel


def check_motion(
    crane: CraneModel, t: np.ndarray, position: np.ndarray, q: np.ndarray, tension: np.ndarray
) -> None:
    """Raise InfeasibleMotionError naming the first time and reason the motion is impossible.

    ``position`` is the load position (3, N), ``q`` the paper-order coordinates (5, N) and
    ``tension`` the signed rope tension (N,).
    """
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(tension))):
        i = int(np.flatnonzero(~(np.isfinite(q).all(axis=0) & np.isfinite(tension)))[0])
        raise InfeasibleMotionError(f"non-finite crane state at t = {t[i]:.4g} s", time=float(t[i]))
    above = np.flatnonzero(position[2] >= 0)
    if above.size:
        i = above[0]
        raise InfeasibleMotionError(
            f"load above the girder plane at t = {t[i]:.4g} s: z = {position[2, i]:.4g} m, "
            "allowed z < 0",
            time=float(t[i]),
        )
    slack = np.flatnonzero(~(tension > 0))
    if slack.size:
        i = slack[0]
        raise InfeasibleMotionError(
            f"slack rope at t = {t[i]:.4g} s: the required rope tension is {tension[i]:.4g} N "
            "(the load would have to fall faster than gravity)",
            time=float(t[i]),
        )
    model = crane.system.model
    lower = crane.to_paper(model.lowerPositionLimit)
    upper = crane.to_paper(model.upperPositionLimit)
    outside = (q < lower[:, None]) | (q > upper[:, None])
    if outside.any():
        coord, i = np.argwhere(outside.T)[0][::-1]
        name = PAPER_COORDINATES[coord]
        raise InfeasibleMotionError(
            f"load out of reach at t = {t[i]:.4g} s: {name} = {q[coord, i]:.4g} is outside its "
            f"joint limits [{lower[coord]:.4g}, {upper[coord]:.4g}] in {crane.params.urdf.name}",
            time=float(t[i]),
        )
