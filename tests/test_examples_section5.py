"""examples/reproduce_section5.py in --fast mode: the table and the pictures appear, Delaunay classes converge."""
from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "examples" / "reproduce_section5.py"


def test_reproduce_section5_fast(tmp_path):
    out = tmp_path / "s5"
    proc = subprocess.run([sys.executable, str(SCRIPT), "--fast", "--max-iters", "400", "-o", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    for name in ("section5.md", "section5.csv", "runs.csv"):
        assert (out / name).stat().st_size > 0
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert "figure2_schoenhardt.png" in pngs and "figure1_delaunay_square.png" in pngs
    assert len(pngs) == 6
    for p in out.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*tmp*")), "temporary files left behind"
    rows = {r["class"]: r for r in csv.DictReader((out / "section5.csv").open())}
    assert set(rows) >= {"delaunay_square", "delaunay_disc", "flipped", "polygon_convex", "polygon_nonconvex",
                         "schoenhardt"}
    for cls in ("delaunay_square", "delaunay_disc"):
        assert int(rows[cls]["meshes"]) == 10
        assert float(rows[cls]["converged_plain"]) == 1.0
        assert float(rows[cls]["converged_accel"]) == 1.0
        assert int(rows[cls]["lp_strict"]) == 10
    assert int(rows["schoenhardt"]["lp_none"]) == 1
    md = (out / "section5.md").read_text()
    assert "| delaunay_square | 10 |" in md
