"""The ``profile`` planner: the shortest duration of the scenario's own path (shape and τ0/τ kept).

Every path scales in time (``path.with_duration``): the line (6.1), the cylindrical path and a
waypoint path keep their shape and the profile's τ0/τ ratio, timed waypoints and tables scale all
their times. The inputs grow like 1/τ² plus the static part, the speeds like 1/τ, the swing with
the acceleration, so feasibility is monotone in τ: bracket the shortest feasible τ by doubling and
halving, then bisect on the flatness map (exact) to ``tol`` seconds.
"""

from __future__ import annotations

import math
import time

from crane_sim.errors import InfeasibleMotionError
from crane_sim.plan.assess import Assessment, LoadPath, assess, check_requestable
from crane_sim.plan.flat_map import FlatMap
from crane_sim.plan.limits import Limit
from crane_sim.plan.result import PLAN_TARGET, PlanResult

__all__ = ["plan_profile"]

#: Bisection stops when the bracket is narrower than this [s] (the issue's 1 ms).
DURATION_TOL = 1e-3
#: Grid step of the bisection's checks and of the final dense check [s].
SEARCH_STEP, DENSE_STEP = 5e-3, 1e-3
#: Grid sizes of the checks are multiples of this many samples, and at most MAX_SEARCH.
BLOCK, MAX_SEARCH = 256, 16_384
#: Bracketing gives up past this many doublings or halvings.
MAX_BRACKET = 12


def plan_profile(
    flat: FlatMap,
    path: LoadPath,
    limits: tuple[Limit, ...],
    tol: float = DURATION_TOL,
    target: float = PLAN_TARGET,
) -> PlanResult:
    """Shortest duration of ``path`` keeping every limit's use ≤ ``target``.

    Raises:
        InfeasibleMotionError: a bound no duration can meet (:func:`check_requestable`), or no
            duration up to 2^12 times the given one keeps the limits.
    """
    start = time.perf_counter()
    check_requestable(flat, path, limits, target)
    evaluations = 0
    last: Assessment | None = None

    def check(duration: float, dense: bool = False) -> Assessment:
        """The path in ``duration``: on the dense grid, or on a search grid of a whole number of
        BLOCKs (at most SEARCH_STEP apart) that consecutive checks share, so that the last
        check's poses start Newton."""
        nonlocal evaluations, last
        evaluations += 1
        if dense:
            step = DENSE_STEP
        else:
            count = min(MAX_SEARCH, max(200, math.ceil(duration / SEARCH_STEP / BLOCK) * BLOCK))
            step = duration / count
        guess = last.motion if last is not None else None
        last = assess(flat, path.with_duration(duration), limits, step, target, guess)
        return last

    low = high = path.duration
    if check(high).feasible:
        for _ in range(MAX_BRACKET):
            low /= 2.0
            if not check(low).feasible:
                break
            high = low
        else:
            raise InfeasibleMotionError(f"no limit binds even at {low:.3g} s: nothing to plan")
    else:
        for _ in range(MAX_BRACKET):
            low, high = high, 2.0 * high
            if check(high).feasible:
                break
        else:
            raise InfeasibleMotionError(
                f"the path breaks a limit even in {high:.4g} s ({2**MAX_BRACKET} times the "
                f"given duration): {last.reason if last is not None else ''}"
            )
    while high - low > tol:
        mid = 0.5 * (low + high)
        low, high = (low, mid) if check(mid).feasible else (mid, high)
    final = check(high, dense=True)
    if not final.feasible:  # the dense grid found a peak between the search samples
        low, step = high, tol
        while not final.feasible:
            high, step = high + step, 2.0 * step
            final = check(high, dense=True)
        while high - low > tol:
            mid = 0.5 * (low + high)
            candidate = check(mid, dense=True)
            low, high, final = (low, mid, candidate) if candidate.feasible else (mid, high, final)
    return PlanResult(
        method="profile",
        path=path.with_duration(high),
        assessment=final,
        stats={
            "evaluations": evaluations,
            "bracket_s": [low, high],
            "wall_time_s": time.perf_counter() - start,
        },
    )
