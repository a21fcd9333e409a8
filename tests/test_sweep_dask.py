"""Sweeps on Dask: an embedded LocalCluster and a cluster started apart (``dask scheduler`` and two
``dask worker`` processes on 127.0.0.1, shared by the tests of this module), same results either
way; a killed worker, a case that kills its worker every time, a killed sweep and --resume, Ctrl-C.

The cases are tiny (tests/test_sweep.py's 12 s maneuver at Δt = 0.04, ~0.3 s each).
"""

from __future__ import annotations

import csv
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from test_sweep import SAMPLE, SWEEPS, sweep_file

from crane_sim.cli import main
from crane_sim.io.folders import MANIFEST
from crane_sim.io.run_folder import read_run
from crane_sim.io.scenario import load_scenario
from crane_sim.studies import load_sweep, run_sweep
from crane_sim.studies.store import PART_CSV, case_folder_name
from crane_sim.studies.sweep import (
    CSV_NAME,
    JSON_NAME,
    TIMING_COLUMNS,
    WORST_CASE_NAME,
    format_report,
)

DATA = Path(__file__).resolve().parent / "data"
WORKERS = 2


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _wait_for_workers(address: str, count: int, timeout: float = 90.0) -> list[int]:
    """Wait until ``count`` workers are connected; their process ids."""
    from distributed import Client

    deadline = time.monotonic() + timeout
    with Client(address, timeout="20s") as client:
        while len(client.nthreads()) < count:
            assert time.monotonic() < deadline, f"only {len(client.nthreads())} Dask workers"
            time.sleep(0.2)
        return sorted(client.run(os.getpid).values())


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """``dask scheduler`` and two ``dask worker --nthreads 1`` on 127.0.0.1 (β = 666 kills its
    worker: tests/data/crash_on_beta_666.py); the scheduler gives up a case after 2 deaths."""
    logs = tmp_path_factory.mktemp("dask")
    address = f"tcp://127.0.0.1:{_free_port()}"
    env = {**os.environ, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "1"}
    common = {"env": env, "stdout": subprocess.DEVNULL, "start_new_session": True}
    processes = [
        subprocess.Popen(
            ["dask", "scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1],
             "--no-dashboard"],
            stderr=(logs / "scheduler.log").open("w"), **common,
        )
    ]  # fmt: skip
    for k in range(WORKERS):
        processes.append(
            subprocess.Popen(
                ["dask", "worker", address, "--nthreads", "1", "--no-dashboard",
                 "--preload", str(DATA / "crash_on_beta_666.py")],
                stderr=(logs / f"worker{k}.log").open("w"), **common,
            )
        )  # fmt: skip
    try:
        _wait_for_workers(address, WORKERS)
        yield address
    finally:
        for process in reversed(processes):
            os.killpg(process.pid, signal.SIGTERM)
        for process in processes:
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()


def read_rows(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        return list(reader.fieldnames or []), list(reader)


def without_timings(path: Path) -> list[list[str]]:
    header, rows = read_rows(path)
    kept = [c for c in header if c not in TIMING_COLUMNS]
    return [kept, *([row[c] for c in kept] for row in rows)]


def _rows_in(part: Path) -> int:
    if not part.is_file():
        return 0
    return max(part.read_text(encoding="utf-8").count("\n") - 1, 0)


def _wait_for_rows(part: Path, count: int, process=None, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while _rows_in(part) < count:
        assert process is None or process.poll() is None, "the sweep ended early"
        assert time.monotonic() < deadline, f"{part}: fewer than {count} rows"
        time.sleep(0.02)


# --------------------------------------------------------------------------------------------------


def test_cluster_and_local_runs_give_the_same_sweep_csv(cluster, tmp_path: Path, capsys) -> None:
    """Grid × sample on the separate cluster and on the embedded one: the same sweep.csv."""
    body = '[grid]\n"control.beta" = [10, 3000]\n' + SAMPLE.replace("count = 5", "count = 2")
    path = sweep_file(tmp_path / "in", body)
    remote, local = tmp_path / "remote", tmp_path / "local"
    assert main(["sweep", str(path), "--scheduler", cluster, "--out", str(remote)]) == 0
    report = capsys.readouterr()
    assert f"Dask scheduler at {cluster}, 2 workers" in report.err
    for text in ("β = 10 (2 cases):", "figure of merit", "p50", "p95", "p99", "max |ez|"):
        assert text in report.out
    assert "failed: 2 of 4 (50 %)" in report.out  # β = 3000 diverges for both samples
    argv = ["sweep", str(path), "--workers", "2", "--out", str(local), "--figure-format", "svg"]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "embedded LocalCluster" in err and "dashboard: http://" in err
    assert without_timings(remote / CSV_NAME) == without_timings(local / CSV_NAME)
    header, rows = read_rows(local / CSV_NAME)
    assert [r["case"] for r in rows] == [
        f"control.beta={b},sample={s}" for b in (10, 3000) for s in (0, 1)
    ]
    assert header[:6] == [
        "case", "control.beta", "plant.trolley_damping", "plant.initial_offset[0]",
        "plant.initial_offset[1]", "plant.initial_offset[2]",
    ]  # fmt: skip
    assert [r["status"] for r in rows[:2]] == ["ok", "ok"]
    assert all(r["status"].startswith("failed at t = ") for r in rows[2:])
    assert float(rows[0]["max_abs_ez_m"]) == pytest.approx(float(rows[0][header[5]]) - 0, abs=0.2)
    assert sorted(p.name for p in local.iterdir()) == [
        MANIFEST, "figures", CSV_NAME, JSON_NAME, WORST_CASE_NAME
    ]  # fmt: skip
    assert (remote / "figures" / "tiny_distributions.png").stat().st_size > 10_000
    vector = (local / "figures" / "tiny_distributions.svg").read_text()
    assert vector.startswith("<?xml") and "distributions over" not in vector  # no title
    assert not (tmp_path / "local.partial").exists()
    worst = load_scenario(local / WORST_CASE_NAME)
    assert worst.control.beta == 3000 and worst.name == "tiny_worst"
    document = json.loads((local / JSON_NAME).read_text())
    assert document["report"]["all"]["failed"] == 2
    by_point = document["report"]["by_grid_point"]["β = 10"]["figures_of_merit"]["max |ez|"]
    assert by_point["n"] == 2 and by_point["max"] == pytest.approx(
        1e3 * max(float(r["max_abs_ez_m"]) for r in rows[:2])
    )


def test_gain_study_on_the_cluster_keeps_runs_and_overlays_errors(cluster, tmp_path: Path) -> None:
    sweep = load_sweep(sweep_file(tmp_path, '[grid]\n"control.beta" = [10, 30, 3000]\n'))
    result = run_sweep(sweep, tmp_path / "out", scheduler=cluster, keep_runs=True)
    assert [c.status for c in result.cases][:2] == ["ok", "ok"]
    failed = result.cases[2]
    assert result.failed == [failed] and 0 < failed.failure_time < 1.0
    assert failed.results is not None and 1 < failed.results.t.size < 30  # partial samples kept
    final = [abs(c.figures()["final_ez_m"]) for c in result.cases[:2]]
    assert final[1] < 0.7 * final[0]  # Fig. 7: bigger gains, closer to the reference
    out = tmp_path / "out"
    assert (out / "figures" / "tiny.png").stat().st_size > 10_000
    for case in ("control.beta=10", "control.beta=3000"):
        assert (out / "cases" / case / "trajectory.csv").is_file()
    fig7 = load_sweep(SWEEPS / "gain_study_fig7.toml")  # the shipped study, 20 s, β = 5, 10, 30
    study = run_sweep(replace(fig7, grid=(("control.beta", (5, 10, 30)),)), scheduler=cluster)
    final_ez = [abs(c.figures()["final_ez_m"]) for c in study.cases]
    assert final_ez[0] > final_ez[1] > final_ez[2]
    assert final_ez[1] == pytest.approx(0.00168, abs=3e-4)  # β = 10 leaves 1.7 mm (Fig. 6)


def test_a_monte_carlo_over_the_real_gantry_load(cluster, tmp_path: Path) -> None:
    """The shipped gantry Monte Carlo (4 cases at Δt = 0.04): every real crane carries its own
    sampled load and the hybrid loop on the 200 kg model ends holding it; sweep.csv and the report
    name the gantry's inputs."""
    shipped = load_sweep(SWEEPS / "montecarlo_gantry_load.toml")
    sweep = replace(
        shipped, base=shipped.base.with_overrides(dt=0.04), sample=replace(shipped.sample, count=4)
    )
    out = tmp_path / "out"
    result = run_sweep(sweep, out, scheduler=cluster, keep_runs=True)
    assert [c.status for c in result.cases] == ["ok"] * 4
    header, rows = read_rows(out / CSV_NAME)
    assert header[header.index("final_abs_e_m") + 1 : header.index("limit_use")] == [
        "peak_abs_F_x_N", "peak_abs_F_y_N", "peak_abs_M_w_Nm", "F_x_min_N", "F_x_max_N",
        "F_y_min_N", "F_y_max_N", "M_w_min_Nm", "M_w_max_Nm",
    ]  # fmt: skip
    masses = [float(row["plant.load_mass"]) for row in rows]
    assert min(masses) < 190.0 and max(masses) > 210.0  # lighter and heavier than the model
    for row, m in zip(rows, masses, strict=True):
        run = read_run(out / "cases" / case_folder_name(row["case"]))
        values = run.summary["plant_crane"]["values"]
        assert values["load_mass"] == {
            "value": m, "unit": "kg", "source": "scenario (plant.load_mass)",
        }  # fmt: skip
        assert run.summary["crane"]["values"]["load_mass"]["value"] == 200.0  # the model's
        g, r_w = values["gravity"]["value"], values["M_w.winch_radius"]["value"]
        armature = values["M_w.winch_inertia"]["value"] / r_w**2  # J_w / r_w² on the hoist
        # At t = 0 the load hangs at rest on a vertical rope, so only the hoist feels M_w:
        # (m + J_w / r_w²) l̈ = m g + M_w / r_w, and the rope holds T = m (g − l̈).
        tension = m * (g * armature - run["M_w"][0] / r_w) / (m + armature)
        assert run["tension"][0] == pytest.approx(tension, rel=1e-9)
        assert run["M_w"][-1] == pytest.approx(-m * g * r_w, rel=2e-3)  # holds the real load
        assert float(row["max_abs_e_m"]) < 0.1
        assert float(row["peak_abs_M_w_Nm"]) == np.abs(run["M_w"]).max()
        assert (float(row["F_x_min_N"]), float(row["F_y_max_N"])) == (
            run["F_x"].min(), run["F_y"].max(),
        )  # fmt: skip
    report = format_report(result)
    for label in ("peak |F_x|", "peak |F_y|", "peak |M_w|"):
        assert label in report
    assert "M_b" not in report


def test_a_killed_worker_loses_no_case(cluster, tmp_path: Path) -> None:
    pids = _wait_for_workers(cluster, WORKERS)
    sweep = load_sweep(sweep_file(tmp_path, SAMPLE.replace("count = 5", "count = 8")))
    out = tmp_path / "out"

    def kill_one_worker_mid_sweep() -> None:
        _wait_for_rows(tmp_path / "out.partial" / PART_CSV, 1)
        os.kill(pids[0], signal.SIGKILL)  # its nanny starts a new one; its case goes elsewhere

    killer = threading.Thread(target=kill_one_worker_mid_sweep)
    killer.start()
    result = run_sweep(sweep, out, scheduler=cluster)
    killer.join()
    _, rows = read_rows(out / CSV_NAME)
    assert [r["case"] for r in rows] == [f"sample={k}" for k in range(8)]  # each once, in order
    assert all(r["status"] == "ok" for r in rows) and len(result.cases) == 8
    assert pids[0] not in _wait_for_workers(cluster, WORKERS)


def test_a_case_that_kills_its_worker_every_time_is_reported_failed(cluster, tmp_path) -> None:
    _wait_for_workers(cluster, WORKERS)
    sweep = load_sweep(sweep_file(tmp_path, '[grid]\n"control.beta" = [10, 666]\n'))
    result = run_sweep(sweep, tmp_path / "out", scheduler=cluster)
    ok, killer = result.cases
    assert ok.status == "ok"
    assert killer.status.startswith("failed: worker died: every worker process that ran this case")
    _, rows = read_rows(tmp_path / "out" / CSV_NAME)
    assert rows[1]["status"] == killer.status and rows[1]["max_abs_e_m"] == ""


def test_a_killed_sweep_resumes_with_its_finished_rows_unchanged(
    cluster, tmp_path: Path, capsys
) -> None:
    _wait_for_workers(cluster, WORKERS)
    path = sweep_file(tmp_path / "in", SAMPLE.replace("count = 5", "count = 16"))
    out, part = tmp_path / "out", tmp_path / "out.partial" / PART_CSV
    command = ["sweep", str(path), "--scheduler", cluster, "--out", str(out), "--quiet"]
    sweep = subprocess.Popen([sys.executable, "-m", "crane_sim", *command], start_new_session=True)
    _wait_for_rows(part, 2, sweep)
    sweep.kill()  # SIGKILL: no clean-up at all
    sweep.wait()
    before = part.read_text(encoding="utf-8").splitlines()
    assert 3 <= len(before) < 17 and not out.exists()
    assert main(command) == 2  # without --resume: refused, nothing touched
    assert "holds" in capsys.readouterr().err and part.read_text().splitlines() == before
    assert main([*command, "--resume"]) == 0
    lines = (out / CSV_NAME).read_text(encoding="utf-8").splitlines()
    assert lines[0] == before[0] and len(lines) == 17
    assert set(before[1:]) <= set(lines[1:])  # the finished rows, unchanged to the last digit
    assert [line.split(",")[0] for line in lines[1:]] == [f"sample={k}" for k in range(16)]
    assert json.loads((out / JSON_NAME).read_text())["resumed_cases"] == len(before) - 1
    assert not part.parent.exists()
    capsys.readouterr()
    assert main([*command[:-1], "--resume"]) == 0  # finished already: nothing runs
    assert "nothing to resume" in capsys.readouterr().err
    assert (out / CSV_NAME).read_text(encoding="utf-8").splitlines() == lines


def test_ctrl_c_stops_within_two_seconds_and_keeps_finished_cases(tmp_path: Path) -> None:
    """A terminal's Ctrl-C (SIGINT to the whole process group) with the embedded cluster."""
    path = sweep_file(tmp_path / "in", SAMPLE.replace("count = 5", "count = 40"))
    out, part = tmp_path / "out", tmp_path / "out.partial" / PART_CSV
    command = [sys.executable, "-m", "crane_sim", "sweep", str(path), "--workers", "1"]
    sweep = subprocess.Popen(
        [*command, "--out", str(out)],
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    _wait_for_rows(part, 1, sweep)
    start = time.monotonic()
    os.killpg(sweep.pid, signal.SIGINT)
    _, err = sweep.communicate(timeout=30)
    assert time.monotonic() - start < 2.0
    assert sweep.returncode == 130
    kept = _rows_in(part)
    assert f"interrupted: {kept} of 40 cases finished, kept in {part.parent}" in err
    assert "Traceback" not in err and not out.exists()
    assert _live_processes_in_group(sweep.pid, wait=5.0) == []  # no worker left behind


def _live_processes_in_group(group: int, wait: float) -> list[str]:
    """The processes of a process group that are not zombies, after up to ``wait`` seconds."""
    deadline = time.monotonic() + wait
    while True:
        ps = subprocess.run(
            ["ps", "-o", "stat=,cmd=", "-g", str(group)], capture_output=True, text=True
        )
        live = [line for line in ps.stdout.splitlines() if not line.lstrip().startswith("Z")]
        if not live or time.monotonic() > deadline:
            return live
        time.sleep(0.1)
