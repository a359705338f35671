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
           "20", "--time-limit", "2", "--repeats", "2", "--keep-openblas-env", "--verbose", "-o", str(out)]
    proc = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=170)
    assert proc.returncode == 0, proc.stderr
    data = json.loads((out / "bench.json").read_text())
    assert data["kind"] == "bench" and data["date"]
    assert data["machine"]["nproc"] >= 1 and "numpy" in data["machine"]["versions"]
    rows = data["rows"]
    assert {r["structure"] for r in rows} == {"vault", "dome", "shell", "planar"}
    # --verbose: under each case's progress line, its plain run
    assert proc.stderr.count(" ms/it, floor ") == 4 and proc.stderr.count("\n    plain: ") == 4, proc.stderr
    for r in rows:
        assert r["ok"], r.get("error")
        assert 500 <= r["n_vertices"] <= 2000
        a = r["accelerated"]
        assert a["iterations"] >= 1 and a["evaluations"] >= a["iterations"]
        # two repeats of the accelerated run, reported at the (lower) median, and bit-identical (determinism)
        assert len(a["repeat_totals_s"]) == 2 and a["total_s"] == min(a["repeat_totals_s"])
        assert a["repeats_identical"] is True
        for k in ("assembly_s", "factorisation_s", "solve_s", "update_s", "per_iteration_s"):
            assert a[k] >= 0
        assert r["floor_used_s"] > 0 and r["ratio_per_iteration_floor"] > 0
        assert a["backend"] in r["floor"]
        assert r["maxrss_mb"] > 0 and r["tracemalloc_peak_mb"] > 0
        assert "iteration_ratio" in r["plain"]
    table = (out / "bench.md").read_text()
    assert table.count("\n| ") == len(rows) + 1
    assert table.count(", 2 runs)") == len(rows) and "NOT IDENTICAL" not in table
    assert not list(tmp_path.glob(".bench-out.tmp-*"))


def test_sizes_parsing_and_bad_usage(tmp_path, capsys):
    assert bench.parse_sizes("1e3, 1e4,2500") == [1000, 10000, 2500]
    p = bench.add_arguments(argparse.ArgumentParser())
    for bad in (["--sizes", "1e3,abc"], ["--sizes", "5"], ["--structures", "vault,cathedral"],
                ["--backend", "nope"], ["--repeats", "0"], ["--plain-max-size", "1"],
                ["--plain-max-size", "1e3,1e4"]):
        out = tmp_path / "never"
        code = bench.main(p.parse_args(bad + ["-o", str(out)]))
        assert code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("formfind bench: error: ")
        assert bad[0] in err, err   # the message names the option given
        assert not out.exists()


@pytest.mark.parametrize("kwargs, message", [
    ({"repeats": 0}, r"repeats must be a whole number >= 1, got 0"),          # a raw ValueError before
    ({"repeats": "x"}, r"repeats must be a whole number >= 1, got 'x'"),      # int('x')'s ValueError
    ({"structures": ("vaul",)}, r"structures: unknown 'vaul' \(did you mean 'vault'\?\)"),   # ran, case by case
    ({"tol": 0}, r"tol must be a positive number, got 0"),
    ({"sizes": (5,)}, r"sizes must be a whole number >= 10, got 5"),
    ({"time_limit": -1}, r"time_limit must be a positive number of seconds, got -1"),
    ({"peers": "no"}, r"peers must be True or False, got 'no'"),               # truthy: ran the peers
])
def test_run_bench_checks_its_options_from_python(kwargs, message):
    from formfind.errors import OptionError
    with pytest.raises(OptionError, match=message):
        bench.run_bench(**{"sizes": (1000,), **kwargs})


def test_markdown_table_has_a_row_for_a_failed_case():
    fake = {"date": "d", "machine": {"cpu": "c", "nproc": 1, "platform": "p", "versions": {}, "openblas_note": "n"},
            "rows": [{"structure": "vault", "size_requested": 1000, "ok": False, "error": "boom | bang"}]}
    table = bench.markdown_table(fake)
    assert "error: boom / bang" in table


@pytest.mark.parametrize("key", ["vault", "dome", "shell"])
def test_structures_resolve(key):
    net, source = bench._thrust_network(key, 100)
    assert net.mesh.n_vertices > 50 and len(net.supports) > 0 and source


def test_a_case_killed_during_the_peers_keeps_its_own_figures(tmp_path, monkeypatch):
    """The row is checkpointed before the plain run and before the peers (the 1e4 dome's IPOPT once outlived
    its case process and took the whole row with it)."""
    spec = {"structure": "shell", "size": 200, "tol": 1e-6, "max_iters": 50, "plain_max_iters": 30,
            "backend": "auto", "time_limit": 5.0, "plain": True, "peers": True}
    seen = []

    def peers_that_hang(*a, **k):      # the checkpoint must already be on disk when the peers start
        seen.append(json.loads((tmp_path / "row.json").read_text()))
        raise KeyboardInterrupt

    monkeypatch.setattr(bench, "_run_peers", peers_that_hang)
    args = argparse.Namespace(run_case=json.dumps(spec), case_out=str(tmp_path / "row.json"))
    assert bench._case_main(args) == 130
    row = seen[0]
    assert row["ok"] and row["accelerated"]["iterations"] >= 1 and "iteration_ratio" in row["plain"]
    assert row["incomplete"] == "the peers did not finish" and "killed" in row["peers"]
    assert not list(tmp_path.glob("*.tmp"))

    # the parent, on its hard timeout, takes that checkpoint as the row and says it is incomplete
    def killed(cmd, **kw):
        out = Path(cmd[cmd.index("--case-out") + 1])
        out.write_text(json.dumps(row))
        raise subprocess.TimeoutExpired(cmd, kw.get("timeout"))

    monkeypatch.setattr(bench.subprocess, "run", killed)
    got = bench._run_one(spec, dict(os.environ), hard_timeout=7.0)
    assert got["ok"] and got["accelerated"] == row["accelerated"]
    assert "killed after 7 s" in got["incomplete"]
    table = bench.markdown_table({"date": "d", "machine": {"cpu": "c", "nproc": 1, "platform": "p",
                                                           "versions": {}, "openblas_note": "n"}, "rows": [got]})
    assert "killed error" in table


def test_verbose_lines_name_the_plain_run_the_peers_and_a_failure(capsys):
    row = {"structure": "vault", "size_requested": 1000, "n_vertices": 1024, "ok": True,
           "accelerated": {"status": "converged", "iterations": 12, "total_s": 0.1, "per_iteration_s": 0.008,
                           "backend": "qdldl"},
           "floor_used_s": 0.004, "ratio_per_iteration_floor": 2.0,
           "plain": {"status": "max_iters", "iterations": 500, "total_s": 2.0, "iteration_ratio": 41.7,
                     "iteration_ratio_is_lower_bound": True, "distance_to_accelerated": 3e-7},
           "peers": {"ipopt": {"status": "Solve_Succeeded", "iterations": 25, "time_s": 1.5, "speed_ratio": 15.0},
                     "compas_tna": {"skipped": "compas_tna not installed"}}}
    unconverged = {**row, "plain": None,
                   "peers": {"compas_tna": {"status": "residual", "converged": False, "time_s": 4.0,
                                            "speed_ratio": 12.9, "message": "not converged: residual 1e-3"}}}
    assert bench._detail_lines(unconverged) == [
        "    compas_tna: residual, 4 s, 12.9x formfind's time; not converged: residual 1e-3"]
    lines = bench._detail_lines(row)
    assert lines[0] == ("    plain: max_iters in 500 it, 2 s; iterations >=41.7x the accelerated; distance to it "
                        "3e-07 (diagonals)")
    assert lines[1] == "    ipopt: Solve_Succeeded in 25 it, 1.5 s, 15x formfind's time"
    assert lines[2] == "    compas_tna: skipped, compas_tna not installed"
    failed = {"structure": "dome", "size_requested": 1000, "ok": False, "error": "ValueError: boom",
              "traceback": "Traceback (most recent call last):\n  File x\n    f()\nValueError: boom\n"}
    assert bench._detail_lines(failed)[-1] == "    ValueError: boom"
    # --quiet and --verbose exclude each other (usage error, exit 2)
    p = bench.add_arguments(argparse.ArgumentParser())
    with pytest.raises(SystemExit) as exc:
        p.parse_args(["--quiet", "--verbose"])
    assert exc.value.code == 2
    assert p.parse_args(["--verbose"]).verbose is True
