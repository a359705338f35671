"""examples/parameterization.py in --fast mode: pictures, OBJs with vt records, the table; perfect never flips."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "examples" / "parameterization.py"


def test_parameterization_example_fast(tmp_path):
    out = tmp_path / "pe"
    proc = subprocess.run([sys.executable, str(SCRIPT), "--fast", "-o", str(out)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    for name in ("dart_quads", "bumpy_triangles", "cap_quads"):
        png = out / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20000, name
        obj = (out / f"{name}.obj").read_text()
        assert "\nvt " in obj and " 1/1 " in obj
    md = (out / "parameterization.md").read_text()
    assert md.count("| perfect | ok | 0 | 0 |") == 3          # no flipped, no degenerate face, every mesh
    # the competitor flips where the example says it does (red faces in the picture)
    assert "dart_quads: flipped faces {'perfect': 0, 'igl-polygon': 1" in proc.stderr
    assert "'cotan': 0" not in proc.stderr.split("bumpy_triangles:")[1].splitlines()[0]
    assert not list(tmp_path.glob(".*tmp*"))
