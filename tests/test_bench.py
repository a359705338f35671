"""``python -m formfind.bench --sizes 1e3`` as a smoke run (no timing is asserted, ever).

The run is capped (``--max-iters``, ``--time-limit``) so the test stays well under a minute; the benchmark's
targets are measured by ``formfind bench`` itself, not here. The OpenBLAS variables are left alone
(``--keep-openblas-env``), as CONTRACT.md asks of tests.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from formfind import bench

ROOT = Path(bench.__file__).resolve().parent.parent


def test_bench_smoke_run(tmp_path):
    out = tmp_path / "bench-out"
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    cmd = [sys.executable, "-m", "formfind.bench", "--sizes", "1e3", "--max-iters", "15", "--plain-max-iters",
           "20", "--time-limit", "2", "--keep-openblas-env", "--quiet", "-o", str(out)]
    proc = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=170)
    assert proc.returncode == 0, proc.stderr
    data = json.loads((out / "bench.json").read_text())
    assert data["kind"] == "bench" and data["date"]
    assert data["machine"]["nproc"] >= 1 and "numpy" in data["machine"]["versions"]
    rows = data["rows"]
    assert {r["structure"] for r in rows} == {"vault", "dome", "shell", "planar"}
    for r in rows:
        assert r["ok"], r.get("error")
        assert 500 <= r["n_vertices"] <= 2000
        a = r["accelerated"]
        assert a["iterations"] >= 1 and a["evaluations"] >= a["iterations"]
        for k in ("assembly_s", "factorisation_s", "solve_s", "update_s", "per_iteration_s"):
            assert a[k] >= 0
        assert r["floor_used_s"] > 0 and r["ratio_per_iteration_floor"] > 0
        assert a["backend"] in r["floor"]
        assert r["maxrss_mb"] > 0 and r["tracemalloc_peak_mb"] > 0
        assert "iteration_ratio" in r["plain"]
    table = (out / "bench.md").read_text()
    assert table.count("\n| ") == len(rows) + 1
    assert not list(tmp_path.glob(".bench-out.tmp-*"))


def test_sizes_parsing_and_bad_usage(tmp_path, capsys):
    assert bench.parse_sizes("1e3, 1e4,2500") == [1000, 10000, 2500]
    p = bench.add_arguments(argparse.ArgumentParser())
    for bad in (["--sizes", "1e3,abc"], ["--sizes", "5"], ["--structures", "vault,cathedral"],
                ["--backend", "nope"]):
        out = tmp_path / "never"
        code = bench.main(p.parse_args(bad + ["-o", str(out)]))
        assert code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "formfind bench:" in err
        assert not out.exists()


def test_markdown_table_has_a_row_for_a_failed_case():
    fake = {"date": "d", "machine": {"cpu": "c", "nproc": 1, "platform": "p", "versions": {}, "openblas_note": "n"},
            "rows": [{"structure": "vault", "size_requested": 1000, "ok": False, "error": "boom | bang"}]}
    table = bench.markdown_table(fake)
    assert "error: boom / bang" in table


@pytest.mark.parametrize("key", ["vault", "dome", "shell"])
def test_structures_resolve(key):
    net, source = bench._thrust_network(key, 100)
    assert net.mesh.n_vertices > 50 and len(net.supports) > 0 and source
