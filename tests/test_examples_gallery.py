"""The examples gallery runs as is in --fast mode and writes what it promises (pictures, result folders, tables).

Both scripts run at the same time (two subprocesses, ``sys.executable``) to keep this file quick.
"""
from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("gallery")
    jobs = {}
    for script in ("freeform_shell.py", "cross_vault_and_dome_on_columns.py"):
        out = root / script[:-3]
        jobs[script] = (out, subprocess.Popen([sys.executable, str(EXAMPLES / script), "--fast", "-o", str(out)],
                                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    done = {}
    for script, (out, proc) in jobs.items():
        stdout, stderr = proc.communicate(timeout=600)
        done[script] = (out, proc.returncode, stdout, stderr)
    return done


def check_png(path: Path):
    from matplotlib.image import imread
    data = path.read_bytes()
    assert data[:8] == PNG, path
    img = imread(path)
    assert img.shape[0] > 100 and img.shape[1] > 100
    assert img[..., :3].std() > 0.02, f"{path.name} is a blank canvas"


def check_result_folder(folder: Path) -> dict:
    from formfind.schema import read_result_json
    summary = read_result_json(folder)  # validates against the result schema
    assert summary["kind"] == "thrust" and summary["converged"] is True
    assert summary["residual_max_rel"] <= 1e-9
    for name in ("network.png", "force_diagram.png", "convergence.png"):
        check_png(folder / name)
    for name in ("network.obj", "network.vtp", "forces.csv", "reactions.csv", "report.html"):
        assert (folder / name).stat().st_size > 0, name
    assert not [p for p in folder.parent.iterdir() if p.name.startswith(".")], "temporary folders left behind"
    return summary


def test_freeform_shell(runs):
    out, rc, stdout, stderr = runs["freeform_shell.py"]
    assert rc == 0, stderr
    assert "read in mm" in stdout and "converged" in stdout
    s = check_result_folder(out / "result")
    assert s["input_units"] == "mm" and len(s["input_sha256"]) == 64
    for name in ("displacement.png", "network_top.png", "freeform_shell.png"):
        check_png(out / name)
    # the designer's file is in millimetres and the result in metres: read in mm, the same mesh
    from formfind.formats import read_any
    from formfind.output import read_result_folder
    design = read_any(out / "designer_shell_mm.obj", units="mm")
    back = read_result_folder(out / "result")
    assert design.n_vertices == s["n_vertices"] and design.n_faces == s["n_faces"] > 0
    assert set(np.unique(design.face_degrees)) <= {4, 5, 6} and 6 in design.face_degrees
    span = np.ptp(back["vertices"][:, :2], axis=0)
    assert np.allclose(span, np.ptp(design.vertices[:, :2], axis=0), rtol=0.05)
    # the force diagram closes
    assert s["dual_closure_max"] is not None and s["dual_closure_max"] < 1e-8


def test_cross_vault_and_fan_vault(runs):
    out, rc, stdout, stderr = runs["cross_vault_and_dome_on_columns.py"]
    assert rc == 0, stderr
    check_png(out / "cross_vault_and_fan_vault.png")
    rows = list(csv.DictReader((out / "columns.csv").open()))
    for name, n_supports in (("cross-vault", 4), ("fan-vault", 8)):
        s = check_result_folder(out / name)
        check_png(out / f"{name}_displacement.png")
        mine = [r for r in rows if r["structure"] == name]
        assert len(mine) == n_supports == s["n_supports"]
        # the supports carry the whole load: vertical reactions sum to the total load
        assert np.isclose(sum(float(r["vertical_kN"]) for r in mine), s["total_load"], rtol=1e-9)
        assert all(float(r["vertical_kN"]) > 0 and float(r["horizontal_kN"]) > 0 for r in mine)
    md = (out / "columns.md").read_text()
    assert md.count("| cross-vault |") == 4 and md.count("| fan-vault |") == 8
    # the fan vault's interior columns (+-3, +-3) take more than its corners
    fan = [r for r in rows if r["structure"] == "fan-vault"]
    inner = [float(r["vertical_kN"]) for r in fan if abs(abs(float(r["x"])) - 3) < 0.5]
    corner = [float(r["vertical_kN"]) for r in fan if abs(abs(float(r["x"])) - 6) < 0.5]
    assert len(inner) == 4 and len(corner) == 4 and min(inner) > max(corner)
    json.loads((out / "fan-vault" / "result.json").read_text())


@pytest.mark.parametrize("script", ["freeform_shell.py", "cross_vault_and_dome_on_columns.py"])
def test_help_has_an_example(script):
    proc = subprocess.run([sys.executable, str(EXAMPLES / script), "--help"], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0 and "--fast" in proc.stdout and "example:" in proc.stdout
