import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_assess_arch_example_fast(tmp_path):
    out = tmp_path / "arch"
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "assess_arch.py"), "--fast", "-o", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    fig = json.loads((out / "assess_arch.json").read_text())
    assert abs(fig["min_thickness_ratio"] / 0.1075 - 1) < 0.02
    assert fig["min_thrust_kN"] < fig["max_thrust_kN"]
    assert fig["residual_max_rel"] <= 1e-9 and fig["bounds_ok"]
    for name in ("min_thickness.png", "min_thrust.png", "max_thrust.png"):
        assert (out / name).stat().st_size > 1000
