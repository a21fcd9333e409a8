"""Every shipped scenario's trajectory.csv against a baseline folder of earlier runs, column by column.

Issue 13's "results unchanged" check: each scenario of ``crane-sim list`` is run with
``crane-sim run NAME --out DIR --no-figures --no-rerun --quiet`` and its CSV compared with
``BASELINE/<folder>/trajectory.csv`` (the folders ``m1_flat``, ``m1_bdf2``, ``m1_bdf4`` are
maneuver1_cylindrical with ``--method flat|bdf2|bdf4``). For each column the difference is
measured relative to that column's peak in the baseline, max |new − old| / max |old|, so a column
crossing zero is not inflated; a column at zero throughout is compared absolutely. Scenarios
without a baseline folder and columns added or removed are listed, not hidden.

    python benchmarks/compare_baseline.py [BASELINE] [--tol 1e-9]     (default /work/baseline)

Scenarios changed on purpose since the baseline (:data:`CHANGED_ON_PURPOSE`) are printed apart and
not counted, with the scenario that reproduces the baseline's reading compared in their place
(:data:`RENAMED`). Exits 1 if some other shared column differs by more than ``--tol``.

A closed loop's inputs cannot be held to much below ~1e-9 of their peak: moving the reference
loop's start by one ulp moves wind_gust's M_b by 1.3e-9 of its peak
(``benchmarks/closed_loop_roundoff.py``).
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

VARIANTS = {"m1_flat": ("maneuver1_cylindrical", "flat"),
            "m1_bdf2": ("maneuver1_cylindrical", "bdf2"),
            "m1_bdf4": ("maneuver1_cylindrical", "bdf4")}  # fmt: skip
"""Baseline folders that are a shipped scenario run with another --method."""
CHANGED_ON_PURPOSE = {
    "perturbed_offset_damping": "D_alpha = 15 read as 15 N s/m on l since 6b17ba1; the baseline "
    "read 15 N m s on the winch angle, today's perturbed_offset_damping_literal",
}
RENAMED = {"perturbed_offset_damping": "perturbed_offset_damping_literal"}
"""Baseline folder -> the shipped scenario that runs what the baseline ran."""


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """The columns of a trajectory.csv by name."""
    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    values = np.array(rows[1:], dtype=float)
    return {name: values[:, k] for k, name in enumerate(rows[0])}


def shipped_scenarios() -> list[str]:
    """The names ``crane-sim list`` prints."""
    listing = subprocess.run(
        [sys.executable, "-m", "crane_sim", "list"], check=True, capture_output=True, text=True
    ).stdout
    return [line.split()[0] for line in listing.splitlines() if line.strip()]


def run_scenario(name: str, method: str | None, out: Path) -> dict[str, np.ndarray]:
    """The CSV of ``crane-sim run NAME`` (no figures, no recording) written to ``out``."""
    extra = ["--method", method] if method else []
    subprocess.run(
        [sys.executable, "-m", "crane_sim", "run", name, "--out", str(out), "--no-figures",
         "--no-rerun", "--quiet", *extra],
        check=True, capture_output=True,
    )  # fmt: skip
    return read_csv(out / "trajectory.csv")


def column_differences(new: dict[str, np.ndarray], old: dict[str, np.ndarray]) -> dict[str, float]:
    """max |new − old| / max |old| per shared column (absolute where the old column is all zero)."""
    out = {}
    for name in old.keys() & new.keys():
        if new[name].shape != old[name].shape:
            out[name] = float("inf")
            continue
        scale = np.abs(old[name]).max()
        out[name] = float(np.abs(new[name] - old[name]).max() / (scale if scale > 0 else 1.0))
    return out


def compare(folder: str, name: str, method: str | None, baseline: Path, tmp: Path, tol: float):
    """Print one run's comparison; its largest column difference, or None without a baseline."""
    old_path = baseline / folder / "trajectory.csv"
    label = folder if name == folder else f"{folder} as {name}"
    if not old_path.is_file():
        print(f"{label:34s} no baseline ({old_path} missing)")
        return None
    new = run_scenario(name, method, tmp / label.replace(" ", "_"))
    old = read_csv(old_path)
    diffs = column_differences(new, old)
    worst = max(diffs, key=diffs.__getitem__)
    flag = "OK  " if diffs[worst] <= tol else "DIFF"
    print(f"{label:34s} {flag} worst column {worst:10s} {diffs[worst]:.2e}")
    over = [column for column in sorted(diffs, key=diffs.__getitem__)[::-1] if diffs[column] > tol]
    if over[1:]:
        print(f"{'':39s}also " + ", ".join(f"{c} {diffs[c]:.1e}" for c in over[1:8]))
    added, removed = sorted(new.keys() - old.keys()), sorted(old.keys() - new.keys())
    if added or removed:
        print(f"{'':39s}columns added {added}, removed {removed}")
    return diffs[worst]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("baseline", nargs="?", default="/work/baseline", type=Path)
    parser.add_argument("--tol", type=float, default=1e-9)
    args = parser.parse_args()
    runs = [(name, name, None) for name in shipped_scenarios()]
    runs += [(folder, name, method) for folder, (name, method) in VARIANTS.items()]
    runs += [(folder, name, None) for folder, name in RENAMED.items()]
    worst_all = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for folder, name, method in runs:
            worst = compare(folder, name, method, args.baseline, Path(tmp), args.tol)
            if folder == name and folder in CHANGED_ON_PURPOSE:
                print(f"{'':39s}changed on purpose: {CHANGED_ON_PURPOSE[folder]}")
            elif worst is not None:
                worst_all = max(worst_all, worst)
    print(f"largest relative difference, scenarios not changed on purpose: {worst_all:.2e} "
          f"(tol {args.tol:g})")  # fmt: skip
    return 0 if worst_all <= args.tol else 1


if __name__ == "__main__":
    sys.exit(main())
