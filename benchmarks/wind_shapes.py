"""The wind study of section 6.3 (Figs. 8-9) for several force profiles (issue 12). Prints figures.

The paper gives the force profile on the load only graphically (Fig. 8) and reports max |Δx|
33 mm, |Δy| and |Δz| within 0.4 mm for maneuver 2 under hybrid control, β = 30; it also says the
rope is out of plumb at the target, so its force is still on at t = 20 s. For each profile along
−X (100 N level, linear between the listed points unless said otherwise) this prints the max
|e_x|, |e_y|, |e_z| of the closed loop of ``wind_gust.toml`` with that profile instead, the level
that would give the paper's 33 mm (e_x is linear in the level) and the rope's lean at 20 s.

    python benchmarks/wind_shapes.py
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

import crane_sim
from crane_sim.control.wind import TableWind, Wind

PAPER_EX_MM = 33.0
LEVEL_N = 100.0


def ramp(*points: tuple[float, float]) -> TableWind:
    """A force along −X through (t [s], level [N]) points, held after the last."""
    times = (0.0, *(t for t, _ in points))
    levels = (0.0, *(f for _, f in points))
    return TableWind(times, tuple((-f, 0.0, 0.0) for f in levels))


def main() -> None:
    base = crane_sim.load_scenario("wind_gust")
    assert base.plant is not None and base.plant.wind is not None
    shapes: dict[str, Wind] = {
        "sin² pulse 5-15 s (wind_gust)": base.plant.wind,
        "up 5-6 s, down 14-15 s": ramp((5, 0), (6, LEVEL_N), (14, LEVEL_N), (15, 0)),
        "up 2-3 s, held": ramp((2, 0), (3, LEVEL_N)),
        "up 5-6 s, held (wind_blow at 133 N)": ramp((5, 0), (6, LEVEL_N)),
        "up 5-5.5 s, held": ramp((5, 0), (5.5, LEVEL_N)),
        "up 8-9 s, held": ramp((8, 0), (9, LEVEL_N)),
        "up 10-11 s, held": ramp((10, 0), (11, LEVEL_N)),
    }
    print(f"maneuver 2, hybrid β = 30, force along −X at {LEVEL_N:g} N (paper: 33 / 0.4 / 0.4 mm)")
    print(
        f"{'profile':38s} {'|ex|':>7s} {'|ey|':>7s} {'|ez|':>7s} [mm]  level for 33 mm  lean at 20 s"
    )
    for name, wind in shapes.items():
        results = crane_sim.run(replace(base, plant=replace(base.plant, wind=wind)))
        error = results.summary["closed_loop"]["max_abs_error_m"]
        lean = np.degrees(np.hypot(results["theta1"][-1], results["theta2"][-1]))
        level = LEVEL_N * PAPER_EX_MM / (1e3 * error["x"])
        print(
            f"{name:38s} {1e3 * error['x']:7.2f} {1e3 * error['y']:7.3f} {1e3 * error['z']:7.3f}"
            f"       {level:6.1f} N       {lean:5.2f}°"
        )
    results = crane_sim.run(crane_sim.load_scenario("wind_blow"))
    error = results.summary["closed_loop"]["max_abs_error_m"]
    print(
        "wind_blow.toml (133 N): " + ", ".join(f"|e{k}| {1e3 * v:.3f} mm" for k, v in error.items())
    )


if __name__ == "__main__":
    main()
