"""examples/sweep_vaults.py --fast runs on a local Dask cluster, resumes, and its thrust checks hold."""
from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "sweep_vaults.py"


def test_sweep_vaults_fast(tmp_path):
    pytest.importorskip("distributed")
    out = tmp_path / "sv"
    cmd = [sys.executable, str(EXAMPLE), "--fast", "--workers", "2", "-o", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "8 variants (8 run now, 0 done before, 0 failed)" in proc.stdout
    with open(out / "sweep.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 8 and all(r["converged"] == "True" for r in rows)
    # a shallower vault pushes harder (same supports and thickness)
    by = {(r["supports"], r["thickness"], r["generator.rise"]): float(r["total_thrust"]) for r in rows}
    for (sup, t, rise), thrust in by.items():
        if rise == "1.5":
            assert thrust > 1.5 * by[(sup, t, "3.5")]
    for r in rows:
        assert (out / r["result_dir"] / "result.json").is_file() and (out / r["thumbnail"]).is_file()
    assert (out / "summary.png").is_file() and (out / "contact_sheet.png").is_file()
    # the same command again resumes: nothing to run, no cluster to start
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert again.returncode == 0 and "8 variants (0 run now, 8 done before, 0 failed)" in again.stdout
