"""The comparison-study example runs in fast mode and writes its table and plots."""
from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "compare_catalogue.py"


def test_compare_example_fast(tmp_path):
    out = tmp_path / "cmp"
    p = subprocess.run([sys.executable, str(EXAMPLE), "--fast", "-o", str(out)], capture_output=True, text=True,
                       timeout=900)
    assert p.returncode == 0, p.stderr[-2000:]
    for f in ("comparison.csv", "comparison.md", "comparison.json", "comparison.png", "convergence.png"):
        assert (out / f).stat().st_size > 0, f
    rows = list(csv.DictReader((out / "comparison.csv").open()))
    methods = {(r["structure"], r["method"], r["start"]) for r in rows}
    for s in ("pavilion-vault", "hex-shell", "fan-vault"):
        assert any(m[0] == s and m[1] == "update" for m in methods)
        assert any(m[0] == s and m[1] == "ipopt" for m in methods)
    for r in rows:
        if r["converged"] == "True":
            assert float(r["residual_max_rel"]) <= 1e-9
