"""formfind.compare: the comparison harness (update vs IPOPT cold/warm vs compas_tna), its files and honest rows."""
from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from formfind import compare as cmp
from formfind.errors import FormfindWarning, MeshError, OptionError


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """Two small structures through update and IPOPT (cold and warm), written to a folder."""
    out = tmp_path_factory.mktemp("cmp") / "small"
    res = cmp.compare(["pavilion-vault", "hex-shell"], sizes=[64], methods=("update", "ipopt"), time_limit=120,
                      outdir=out, command="pytest small", warm_up=False)
    return res, out


def test_files_and_rows(small):
    res, out = small
    for name in ("comparison.csv", "comparison.md", "comparison.json", "comparison.png", "convergence.png"):
        assert (out / name).is_file(), name
    keys = [(r["structure"], r["method"], r["start"]) for r in res["rows"]]
    assert keys == [(s, m, st) for s in ("pavilion-vault", "hex-shell")
                    for m, st in (("update", "input"), ("ipopt", "input"), ("ipopt", "warm"))]
    with open(out / "comparison.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["structure"], r["method"], r["start"]) for r in rows] == keys
    assert set(cmp.CSV_FIELDS) <= set(rows[0])
    js = json.loads((out / "comparison.json").read_text())
    assert js["command"] == "pytest small" and len(js["rows"]) == 6
    for k in ("numpy", "scipy", "casadi", "ipopt", "formfind"):
        assert js["versions"][k], k
    md = (out / "comparison.md").read_text()
    assert md.count("| pavilion-vault |") == 3 and md.count("| hex-shell |") == 3
    assert "pytest small" in md


def test_both_methods_meet_the_contract(small):
    res, _ = small
    for r in res["rows"]:
        assert r["converged"], (r["structure"], r["method"], r["start"], r["message"])
        assert r["residual_max_rel"] <= 1e-9
        assert r["n_tension_edges"] == 0 and r["min_force_density"] >= 0.0
        assert r["min_force"] > 0.0
        assert r["timed_out"] is False


def test_warm_ipopt_is_at_least_as_close_as_the_update(small):
    res, _ = small
    for s in ("pavilion-vault", "hex-shell"):
        upd = next(r for r in res["rows"] if r["structure"] == s and r["method"] == "update")
        warm = next(r for r in res["rows"] if r["structure"] == s and r["start"] == "warm")
        assert warm["deviation_rms"] <= upd["deviation_rms"] * (1 + 1e-6) + 1e-12
        assert warm["rms_ratio_to_update"] == pytest.approx(warm["deviation_rms"] / upd["deviation_rms"])
        assert warm["time_ratio_to_update"] > 0


def test_a_state_without_equilibrium_gets_no_deviation_ratio(small):
    """IPOPT's last iterate of an infeasible run (the cross vault at 100 from its input: residual 1, moved 115
    diagonals) was tabled with an RMS ratio of 1894.85 to the update, as if it were a shape. Its ratio is None now
    and comparison.md shows no deviations for it, saying why; comparison.csv keeps them."""
    import copy
    res = copy.deepcopy(small[0])
    rows = [r for r in res["rows"] if r["structure"] == "pavilion-vault"]
    bad = next(r for r in rows if r["method"] == "ipopt" and r["start"] == "input")
    bad.update(residual_max_rel=1.0, deviation_rms=115.3, deviation_max=290.9, converged=False,
               status="infeasible", rms_ratio_to_update=None, time_ratio_to_update=None)
    cmp._add_ratios(rows)
    assert bad["rms_ratio_to_update"] is None and bad["time_ratio_to_update"] > 0
    good = next(r for r in rows if r["start"] == "warm")
    assert good["rms_ratio_to_update"] is not None
    res["rows"] = rows
    md = cmp.comparison_markdown(res)
    line = next(x for x in md.splitlines() if "| ipopt | input | infeasible |" in x)
    assert "290.9" not in line and "115.3" not in line and line.count(" — ") == 3, line
    assert "Deviations are not shown for a state without equilibrium (residual above 1e-09" in md
    assert "Deviations are not shown" not in cmp.comparison_markdown(small[0])
    assert "115.3" in cmp.comparison_csv(res)
    assert cmp._progress_line(bad).endswith("residual 1.00e+00, no equilibrium")
    assert cmp._progress_line(good).endswith(f"rms deviation {good['deviation_rms']:.3g}")


def test_time_limit_gives_an_honest_row(tmp_path):
    out = tmp_path / "tl"
    res = cmp.compare(["pavilion-vault"], sizes=[400], methods=("ipopt",), warm_start=False, time_limit=0.02,
                      outdir=out, warm_up=False)
    (row,) = res["rows"]
    assert row["method"] == "ipopt" and row["converged"] is False and row["timed_out"] is True
    assert row["status"] in ("time_limit", "killed")       # the contract's status; IPOPT's own beside it
    assert row["status"] == "killed" or row["ipopt_status"] == "Maximum_WallTime_Exceeded"
    assert (out / "comparison.csv").read_text().count("\n") == 2
    assert "not converged" in (out / "comparison.md").read_text().lower()


def test_killed_process_gives_an_honest_row():
    spec = {"structure": "pavilion-vault", "size": 100, "method": "ipopt", "start": "input", "time_limit": 0.01,
            "tol": 1e-6, "max_iters": 10, "tna": {}, "state_out": None, "state_in": None}
    row = cmp._run_isolated(spec, 0.05, cmp._case_env())
    assert row["status"] == "killed" and row["timed_out"] is True and row["converged"] is False
    assert "killed" in row["message"]


def test_variants_order():
    assert cmp.variants(["ipopt"]) == [("update", "input"), ("ipopt", "input"), ("ipopt", "warm")]
    assert cmp.variants(["ipopt"], warm_start=False) == [("ipopt", "input")]
    assert cmp.variants(["tna", "update"]) == [("update", "input"), ("tna", "input")]


def test_warm_start_without_update_state_is_a_skipped_row():
    row = cmp.run_variant({"structure": "pavilion-vault", "size": 25, "method": "ipopt", "start": "warm",
                           "time_limit": None, "warm_up": False, "state_in": None})
    assert row["status"] == "skipped" and row["converged"] is False


def test_tna_row_skipped_when_compas_tna_missing(monkeypatch):
    import formfind.tna
    monkeypatch.setattr(formfind.tna, "tna_available", lambda: False)
    row = cmp.run_variant({"structure": "pavilion-vault", "size": 25, "method": "tna", "start": "input",
                           "time_limit": None, "warm_up": False})
    assert row["status"] == "skipped" and "pip install" in row["message"]


@pytest.mark.parametrize("kwargs, match", [
    ({"structures": ["no-such-structure"]}, "unknown structure"),
    ({"structures": ["pavilion-vualt"]}, r"unknown structure 'pavilion-vualt' \(did you mean 'pavilion-vault'\?\)"),
    # a path that is not there is a missing file, not an unknown catalogue name
    ({"structures": ["arch", "designs/vault.obj"]}, r"^designs/vault.obj: no such file; check the path \(a mesh file "
                                                    r"or a .toml spec\), or give a catalogue name"),
    ({"structures": ["/"]}, r"^/: is a directory, not a mesh file or spec"),
    # --sizes and --methods take comma lists; the structures did too, by analogy, and were told 'did you mean arch'
    ({"structures": ["arch,dome-tri"]}, r"^unknown structure 'arch,dome-tri': give the structures as separate "
                                        r"arguments, not a comma list \(formfind compare arch dome-tri; a list"),
    ({"structures": ["arch,dom"]}, r"^unknown structure 'arch,dom' \(did you mean 'arch'\?\)"),
    ({"structures": ["arch"], "methods": ("update", "newton")}, "unknown method"),
    ({"structures": ["arch"], "sizes": [5]}, "sizes"),
    ({"structures": ["arch"], "time_limit": -1}, "time limit"),
    ({"structures": ["arch"], "tna_options": {"beta": 1}}, "unknown compas_tna option"),
    # each of these was an "error" row for every variant (and exit 0) before: now refused before the first one
    ({"structures": ["arch"], "tol": 0.0}, "tol must be a positive number, got 0.0"),
    ({"structures": ["arch"], "max_iters": 0}, "max_iters must be a whole number >= 1, got 0"),
    ({"structures": ["arch"], "backend": "mumps"}, "unknown solver backend 'mumps'"),
    ({"structures": ["arch"], "tna_options": {"alpha": 200}}, r"alpha must be in \[0, 100\]"),
    ({"structures": ["arch"], "tna_options": {"kmax": 0}}, "kmax must be a whole number >= 1"),
])
def test_bad_input(kwargs, match):
    with pytest.raises(OptionError, match=match):
        cmp.compare(**kwargs)


def test_cli_bad_input_exit_2_and_no_folder(tmp_path):
    out = tmp_path / "x"
    p = subprocess.run([sys.executable, "-m", "formfind.compare", "no-such-structure", "-o", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and "unknown structure" in p.stderr
    assert not out.exists()


def test_cli_bad_option_is_refused_before_any_variant(tmp_path):
    out = tmp_path / "x"
    p = subprocess.run([sys.executable, "-m", "formfind.compare", "arch", "--sizes", "25", "--tol", "0", "-o",
                        str(out)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "tol must be a positive number" in p.stderr
    assert not out.exists()


def test_cli_options_of_a_method_not_run_are_refused(tmp_path, capsys):
    """``--tna-kmax`` or ``--tna-alpha`` without tna in --methods, and ``--no-warm-start`` without ipopt, were
    dropped without a word."""
    from formfind.cli import main
    out = tmp_path / "x"
    capsys.readouterr()
    assert main(["compare", "arch", "--sizes", "25", "--methods", "update", "--tna-kmax", "100", "--no-warm-start",
                 "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert ("--tna-kmax, --no-warm-start: options of a method this comparison does not run (--methods update): "
            "drop --tna-kmax and --no-warm-start, or add the method to --methods") in err, err
    assert not out.exists()
    assert main(["compare", "arch", "--sizes", "25", "--methods", "update,ipopt", "--no-warm-start", "--quiet",
                 "-o", str(out)]) == 0


def test_yes_no_options_take_true_or_false_only():
    """``compare(..., warm_start="no")`` ran the warm start (a truthy string); so did ``warm_up="no"``."""
    from formfind.errors import OptionError
    for kwargs in ({"warm_start": "no"}, {"warm_up": "no"}, {"warm_start": 0}):
        with pytest.raises(OptionError, match=rf"{next(iter(kwargs))} must be True or False, got "):
            cmp.compare(["arch"], sizes=[25], methods=("update",), **kwargs)


def test_a_structure_or_size_given_twice_runs_once():
    res = cmp.compare(["arch", "arch"], sizes=[25, 25], methods=("update",), warm_up=False)
    assert [(r["structure"], r["size_requested"], r["method"]) for r in res["rows"]] == [("arch", 25, "update")]


def test_one_string_is_one_structure_one_method_list_or_the_sizes_notation():
    """``compare("arch", sizes="25", methods="update")`` iterated each string by character ("unknown structure
    'a'", "sizes ... got [2, 5]", "unknown method 'u'"); a string now reads as the command line reads it, and a
    size that is not a whole number (150.5 was truncated to 150, True read as 1) or a container that is not one is
    an OptionError naming it."""
    from formfind.errors import OptionError
    res = cmp.compare("arch", sizes="25", methods="update", warm_up=False)
    assert [(r["structure"], r["size_requested"], r["method"]) for r in res["rows"]] == [("arch", 25, "update")]
    for kwargs, match in (({"structures": None}, "structures must be a list of catalogue names.*not NoneType"),
                          ({"sizes": [150.5]}, r"sizes must be a whole number >= 10, got 150\.5"),
                          ({"sizes": [True]}, "sizes must be a whole number >= 10, got True"),
                          ({"sizes": "abc"}, "sizes: 'abc' is not a number"),
                          ({"methods": None}, "methods must be a list of update, ipopt, tna, not NoneType"),
                          ({"methods": "update,ipot"}, r"unknown method 'ipot' \(did you mean 'ipopt'\?\)")):
        with pytest.raises(OptionError, match=match):
            cmp.compare(**{"structures": ["arch"], **kwargs})


def test_mesh_files_are_compared_as_they_are(tmp_path):
    """A comparison study of a designer's own meshes: a mesh file (outer supports, 0.1 m x 20 kN/m3) and a .sss
    file (its own supports) run once each, at their own vertex count, whatever --sizes; before, each variant was
    an error row ("unknown structure") with exit 0. A bad file is refused before any variant runs."""
    from formfind.errors import FileFormatError
    from formfind.io import write_obj
    from formfind.structures import load_structure
    from formfind.thrust import ThrustNetwork, form_find
    mesh = load_structure("pavilion-vault", size=60).mesh
    path = tmp_path / "shell.obj"
    write_obj(path, mesh)
    res = cmp.compare([str(path), "arch"], sizes=[25, 30], methods=("update",), warm_up=False)
    rows = [(r["structure"], r["size_requested"], r["n_vertices"], r["status"]) for r in res["rows"]]
    assert rows[0] == (str(path), None, mesh.n_vertices, "converged") and len(rows) == 3   # the file once
    direct = form_find(ThrustNetwork.from_file(path))
    assert res["rows"][0]["deviation_rms"] == pytest.approx(direct.summary()["deviation_rms"], rel=1e-12)
    bad = tmp_path / "broken.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")
    with pytest.raises((FileFormatError, MeshError), match="broken.obj"):
        cmp.compare([str(bad)], methods=("update",), warm_up=False)


def test_csv_floats_round_trip(small):
    res, out = small
    with open(out / "comparison.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    for a, b in zip(rows, res["rows"]):
        assert float(a["deviation_rms"]) == b["deviation_rms"]
        assert np.isfinite(float(a["time_s"]))


def test_supports_and_loads_reach_every_method():
    """`formfind compare --supports/--thickness/...` (CONTRACT.md: subcommands share option names): before, a
    comparison could only run each structure's own supports and loads. Every method's row is the network the
    options give; the update's row equals form_find on that network."""
    from formfind.structures import load_structure
    from formfind.thrust import ThrustNetwork, form_find
    res = cmp.compare(["pavilion-vault"], sizes=[64], methods=("update", "ipopt"), warm_start=False,
                      warm_up=False, supports="corners", thickness=0.25, live_load=1.5)
    net = ThrustNetwork.from_structure(load_structure("pavilion-vault", size=64)).replaced(
        supports="corners", thickness=0.25, live_load=1.5)
    assert net.support_mask.sum() == 4
    n_free = int((~(net.support_mask | ~net.mesh.referenced)).sum())
    update, ipopt = res["rows"]
    assert update["n_free"] == ipopt["n_free"] == n_free
    assert update["converged"], update["message"]
    # on 4 corners IPOPT ends Infeasible_Problem_Detected (status "infeasible"): an honest row, same network
    assert ipopt["converged"] == (ipopt["status"] == "converged") and "error" not in ipopt["status"]
    direct = form_find(net).summary()
    assert update["deviation_rms"] == pytest.approx(direct["deviation_rms"], rel=1e-12)
    assert update["max_force"] == pytest.approx(direct["max_force"], rel=1e-9)
    assert res["options"]["supports"] == "corners"
    assert res["options"]["loads"] == {"thickness": 0.25, "live_load": 1.5}


def test_supports_and_loads_from_numpy(monkeypatch):
    """From a script, supports as a numpy index array and a numpy scalar thickness ended in "Object of type ndarray
    is not JSON serializable" (the variants run in their own processes); they are plain lists and floats now, and
    a per-vertex thickness array, meaningless across structures, is refused naming the option."""
    from formfind.structures import load_structure
    rim = np.flatnonzero(load_structure("pavilion-vault", size=25).mesh.boundary_vertex_mask)   # (16,) int64
    res = cmp.compare(["pavilion-vault"], sizes=[25], methods=("update",), warm_up=False, supports=rim,
                      thickness=np.float32(0.25))
    row = res["rows"][0]
    assert row["status"] == "converged" and row["n_free"] == 9
    assert res["options"]["supports"] == rim.tolist() and res["options"]["loads"] == {"thickness": 0.25}
    monkeypatch.setattr(cmp, "_run_isolated", lambda *a, **k: pytest.fail("a variant ran"))
    with pytest.raises(OptionError, match="thickness must be one number for every structure"):
        cmp.compare(["pavilion-vault"], sizes=[25], methods=("update",), thickness=np.full(25, 0.1))


def test_units_of_mesh_files(tmp_path):
    """A mesh drawn in mm, compared with units="mm", is the same structure as the one drawn in m (its rise in
    metres the same); read in m it is 1000 times larger. units without a mesh file is refused."""
    from formfind.io import write_obj
    from formfind.structures import load_structure
    mesh = load_structure("pavilion-vault", size=49).mesh
    in_m, in_mm = tmp_path / "vault_m.obj", tmp_path / "vault_mm.obj"
    write_obj(in_m, mesh)
    write_obj(in_mm, mesh.with_vertices(mesh.vertices * 1000.0))
    kw = dict(methods=("update",), warm_up=False)
    metres = cmp.compare([str(in_m)], **kw)["rows"][0]
    in_mm_read_as_mm = cmp.compare([str(in_mm)], units="mm", **kw)
    mm = in_mm_read_as_mm["rows"][0]
    with pytest.warns(FormfindWarning, match="give --units mm"):   # reading warnings reach the comparison
        in_mm_read_as_m = cmp.compare([str(in_mm)], units="m", **kw)
    as_m = in_mm_read_as_m["rows"][0]
    assert in_mm_read_as_mm["warnings"] == []
    assert [w.startswith(f"{in_mm}: the mesh spans 1e+04 m") for w in in_mm_read_as_m["warnings"]] == [True]
    assert metres["converged"] and mm["converged"] and as_m["converged"]
    assert mm["rise"] == pytest.approx(metres["rise"], rel=1e-9)
    assert as_m["rise"] == pytest.approx(1000.0 * metres["rise"], rel=1e-6)
    with pytest.raises(OptionError, match="no structure compared is a mesh file"):
        cmp.compare(["arch"], units="mm", **kw)


@pytest.mark.parametrize("kwargs, error, match", [
    ({"supports": "below:-100"}, "SupportError", "below:-100"),
    ({"thickness": -0.1}, "LoadError", "thickness"),
    ({"unit_weight": float("nan")}, "LoadError", "unit weight|unit_weight"),
    ({"unit_weight": 0.0}, "LoadError", "the total load is zero"),    # was an error row per variant, exit 0
])
def test_bad_network_options_are_refused_before_any_variant(kwargs, error, match, monkeypatch):
    from formfind import errors
    monkeypatch.setattr(cmp, "_run_isolated", lambda *a, **k: pytest.fail("a variant ran"))
    with pytest.raises(getattr(errors, error), match=match):
        cmp.compare(["pavilion-vault"], sizes=[25], methods=("update",), warm_up=False, **kwargs)


def test_cli_network_options(tmp_path):
    out = tmp_path / "x"
    p = subprocess.run([sys.executable, "-m", "formfind", "compare", "arch", "--units", "mm", "-o", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "drop --units" in p.stderr, p.stderr
    assert not out.exists()
    p = subprocess.run([sys.executable, "-m", "formfind", "compare", "pavilion-vault", "--sizes", "25",
                        "--methods", "update", "--supports", "corners", "--thickness", "0.2", "--quiet", "-o",
                        str(out)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    saved = json.loads((out / "comparison.json").read_text())
    assert saved["options"]["supports"] == "corners" and saved["options"]["loads"] == {"thickness": 0.2}
    assert saved["rows"][0]["n_free"] == saved["rows"][0]["n_vertices"] - 4
    assert "Every structure with supports `corners`, thickness 0.2 m." in (out / "comparison.md").read_text()


def test_load_options_on_a_file_with_stored_loads_warn(tmp_path):
    """A .sss file's stored loads replace --thickness at its vertices (formfind solve warns so); compare ran it
    silently. The warning is raised before the first run and kept in comparison.json and comparison.md."""
    from formfind.errors import FormfindWarning
    from formfind.structures import load_structure
    mesh = load_structure("pavilion-vault", size=36).mesh
    pinned = mesh.boundary_vertex_mask
    stored = np.where(np.arange(mesh.n_vertices) % 2 == 0, 0.0, 1.5)
    from formfind.testing import sss_text
    path = tmp_path / "net.sss"
    path.write_text(sss_text(mesh, stored, pinned))
    with pytest.warns(FormfindWarning, match=r"the file gives the loads of 18 of 36 vertices.*thickness applies only"):
        res = cmp.compare([str(path)], methods=("update",), warm_up=False, thickness=0.2, outdir=tmp_path / "out")
    assert len(res["warnings"]) == 1 and str(path) in res["warnings"][0]
    assert "Warning: " + res["warnings"][0] in (tmp_path / "out" / "comparison.md").read_text()
    assert cmp.compare([str(path)], methods=("update",), warm_up=False)["warnings"] == []    # no option: no note


def test_table_figures_of_a_diverged_row_stay_short():
    """comparison.md prints ratios to four decimals; a cold IPOPT row that ended infeasible far from the input
    (cross-vault: RMS deviation 3.5e14) printed its ratio as 5785693741874024.0000."""
    assert cmp._fmt(0.71954, ".4f") == "0.7195" and cmp._fmt(1.0, ".4f") == "1.0000"
    assert cmp._fmt(5785693741874024.0, ".4f") == "5.786e+15"
    assert cmp._fmt(None) == "—" and cmp._fmt(True) == "yes" and cmp._fmt(12345.0, ".3g") == "1.23e+04"


def test_cli_method_and_verbose(tmp_path):
    """--method is the shared name of CONTRACT.md (solve, param) for --methods; --verbose prints the whole
    message of each row that did not converge, --quiet with --verbose is a usage error."""
    out = tmp_path / "x"
    p = subprocess.run([sys.executable, "-m", "formfind", "compare", "pavilion-vault", "--sizes", "25",
                        "--method", "update", "--max-iters", "2", "--verbose", "-o", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    saved = json.loads((out / "comparison.json").read_text())
    assert [(r["method"], r["status"]) for r in saved["rows"]] == [("update", "max_iters")]
    assert f"  pavilion-vault n=25 update [input]: max_iters: {saved['rows'][0]['message']}\n" in p.stderr
    assert f"- pavilion-vault n=25 update [input]: max_iters: {saved['rows'][0]['message']}" in \
        (out / "comparison.md").read_text()
    p = subprocess.run([sys.executable, "-m", "formfind", "compare", "arch", "--quiet", "--verbose", "-o",
                        str(tmp_path / "y")], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "not allowed with argument" in p.stderr and not (tmp_path / "y").exists()


def test_a_bad_spec_file_is_refused_before_the_first_run(tmp_path):
    """A spec file with a bad generator parameter, or a sweep spec, given to compare ran every variant into an
    error row and exited 0; each spec file is built once per size before the first run now (exit 2 on the
    command line, the field named), as mesh files and the support and load options were."""
    from formfind.errors import SpecError
    from formfind.structures import _catalogue_entries
    text = _catalogue_entries()["arch"].read_text(encoding="utf-8")
    assert "rise = 3.0" in text
    bad = tmp_path / "badarch.toml"
    bad.write_text(text.replace("rise = 3.0", "rise = -1"))
    with pytest.raises(SpecError, match=r"badarch\.toml: field 'parameters\.rise' must be a positive number"):
        cmp.compare([str(bad), "arch"], sizes=[25], methods=("update",), warm_up=False)
    sweep_spec = tmp_path / "sweep.toml"
    sweep_spec.write_text('[base]\nstructure = "arch"\n[parameters]\nthickness = [0.1]\n')
    out = tmp_path / "cmp"
    p = subprocess.run([sys.executable, "-m", "formfind.compare", str(sweep_spec), "--methods", "update", "-o",
                        str(out)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "is a sweep spec" in p.stderr, p.stderr
    assert not out.exists()
    good = tmp_path / "arch.toml"
    good.write_text(text)
    assert cmp.compare([str(good)], sizes=[25], methods=("update",), warm_up=False)["rows"][0]["status"] == \
        "converged"
