"""The second shipped crane type: the overhead gantry crane of models/gantry_crane.urdf.

Its closed form is the oracle of its DAE solution; the hybrid controller and the plant run on it
unchanged (with a real load heavier than the model's); figures and the recording come from its URDF.
"""

from __future__ import annotations

import numpy as np
import pytest

from crane_sim.io import rerun_log
from crane_sim.io.plots import write_figures
from crane_sim.io.results import Results
from crane_sim.io.scenario import load_scenario
from crane_sim.runner import run

COORDINATES = ("bridge", "trolley", "hoist", "theta1", "theta2")


@pytest.fixture(scope="module")
def line() -> dict[str, Results]:
    scenario = load_scenario("gantry_line").with_overrides(dt=0.02)
    return {m: run(scenario.with_overrides(method=m)) for m in ("flat", "bdf4")}


def test_the_gantry_is_read_from_its_urdf(line) -> None:
    results = line["bdf4"]
    assert results.coordinate_names == COORDINATES
    assert results.input_names == ("F_x", "F_y", "M_w")
    values = results.summary["crane"]["values"]
    assert (values["load_mass"]["value"], values["load_mass"]["source"]) == (200.0, "URDF")
    assert values["M_w.winch_radius"]["source"] == "URDF transmission 'M_w'"
    assert results["M_w"][0] == pytest.approx(-200.0 * 9.81 * 0.1, rel=1e-12)


def test_the_closed_form_is_the_oracle_of_the_gantry_dae(line) -> None:
    flat, bdf4 = line["flat"], line["bdf4"]
    assert max(np.abs(bdf4[c] - flat[c]).max() for c in COORDINATES) < 1e-9
    load = np.vstack([bdf4[c] for c in ("x", "y", "z")])
    reference = np.vstack([bdf4[c] for c in ("x_ref", "y_ref", "z_ref")])
    assert np.abs(load - reference).max() < 1e-9
    t = flat.t
    away = np.all([np.abs(t - j) > 0.2 for j in (0.0, 4.0, 12.0, 16.0)], axis=0)
    for name in flat.input_names:
        scale = np.abs(flat[name]).max()
        assert np.abs(bdf4[name] - flat[name])[away].max() < 1e-5 * scale, name
    # the trolley travels along y on the bridge: its side reaction λ̄1 (2.10) is the bridge pushing
    # it along x, which accelerates the trolley (50 kg, with the bridge) and the load (200 kg)
    side = flat.extra["reactions"][0]
    bridge_push = 50.0 * flat.extra["ddq"][0] + 200.0 * flat.extra["reference"][2][0]
    np.testing.assert_allclose(side, bridge_push, rtol=0, atol=1e-9 * np.abs(bridge_push).max())


def test_figures_and_recording_are_drawn_from_the_gantry(line, tmp_path) -> None:
    results = line["bdf4"]
    names = {p.name for p in write_figures(results, tmp_path)}
    assert {"fig4_paths.png", "fig5_motion.png"} <= names
    ground, _, _ = rerun_log._scene_view(results)
    assert ground == pytest.approx(-8.2)  # the underside of the URDF's ground slab
    path = rerun_log.write_recording(results, tmp_path)
    entities = rerun_log.recorded_entity_paths(path)
    assert {f"crane/joints/{j}" for j in COORDINATES} <= entities
    assert any(e.startswith("crane/gantry_crane/") for e in entities)
    assert not any("rotary_crane" in e or "tower" in e for e in entities)
    times, swing = rerun_log.read_scalar_series(path, "plots/q/theta2")
    np.testing.assert_array_equal(swing, results["theta2"])
    np.testing.assert_allclose(times, results.t, atol=1e-9)


def test_hybrid_control_holds_a_heavier_real_load_on_the_gantry() -> None:
    results = run(load_scenario("gantry_wind"))
    loop = results.summary["closed_loop"]
    assert loop["status"] == "ok"
    assert loop["max_error_norm_m"] < 0.1
    assert max(abs(e) for e in loop["final_error_m"].values()) < 1e-3
    real = results.summary["plant_crane"]["values"]["load_mass"]
    assert (real["value"], real["source"]) == (240.0, "scenario (plant.load_mass)")
    assert results.summary["crane"]["values"]["load_mass"]["value"] == 200.0
    # the plant's winch holds the real 240 kg at the end: M_w = -m g r_w
    assert results["M_w"][-2] == pytest.approx(-240.0 * 9.81 * 0.1, rel=2e-3)
