"""Faults during a run (issue 8): non-convergence, numerical breakdown, interrupts, resume, determinism.

* non-convergence within the cap: status and message say so, the last exact ``(x, w)`` pair is returned and
  saved (CLI exit 1, the result folder whole);
* numerical breakdown (a factorisation that fails, a solve that returns NaN, at iteration k; extreme weights):
  detected, reported with the iteration, never written into an output file;
* interrupt (KeyboardInterrupt from a callback mid-run, inside ``write_result_folder``, inside one file's
  write): the previous result folder survives untouched, or nothing is left; never a half-written file;
* resume from saved weights (``--resume OUTDIR``) starts from them;
* determinism: the same input and options give bit-identical results.
"""
from __future__ import annotations

import html
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

import formfind.thrust as thrust_mod
from formfind.cli import main
from formfind.errors import NumericalBreakdown, OptionError
from formfind.laplacian import LaplacianSystem
from formfind.loads import LoadCase
from formfind.mesh import PolygonMesh
from formfind.output import read_result_folder, write_result_folder
from formfind.structures import load_structure
from formfind.thrust import ThrustNetwork, form_find

SIZE = "120"
NON_FINITE = re.compile(r"(?<![A-Za-z_])(nan|-?inf|infinity)(?![A-Za-z_])", re.IGNORECASE)


@pytest.fixture(scope="module")
def vault():
    return ThrustNetwork.from_structure(load_structure("pavilion-vault", size=int(SIZE)))


def snapshot(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def leftovers(parent: Path, name: str) -> list:
    """Temporary siblings (``.name.tmp-*`` / ``.name.old-*``) and temporary files inside the folder."""
    out = [p.name for p in parent.iterdir() if p.name.startswith(f".{name}.")]
    if (parent / name).is_dir():
        out += [p.name for p in (parent / name).iterdir() if p.name.startswith(".")]
    return out


def assert_whole_folder_without_nan(out: Path):
    res = json.loads((out / "result.json").read_text())
    for f in res["files"]:
        assert (out / f).is_file() and (out / f).stat().st_size > 0, f
    def no_constant(name):
        raise AssertionError(f"result.json holds {name}")

    json.loads((out / "result.json").read_text(), parse_constant=no_constant)
    for p in out.iterdir():
        if p.suffix in (".csv", ".obj", ".html", ".svg"):
            text = p.read_text()
            # the message may say "estimated distance inf" (no contraction observed yet): words, not data
            text = text.replace(html.escape(res["message"]), "")
            bad = NON_FINITE.search(text)
            assert bad is None, (p.name, bad.group(0) if bad else None)
    state = np.load(out / "state.npz")
    assert np.isfinite(state["vertices"]).all() and np.isfinite(state["weights"]).all()
    return res


def solve_args(out, *extra):
    return ["solve", "pavilion-vault", "--size", SIZE, "-o", str(out), "--no-pictures", "--quiet", *extra]


# ---------------------------------------------------------------------------------------------------- cap
# found in a sample of random networks with free edges (2026-12-21): free vertex 5 lies on the straight rim between
# the supports 0 and 10, so its edges' force densities grow without bound (2e8 times the median after 3000 steps)
STRAIGHT_RIM_V = [[0.0, 0.0, 0.0], [0.0, 2.6762353988631453, 0.0], [0.0, 5.352470797726291, 0.0],
                  [0.0, 8.028706196589436, 0.0], [0.0, 10.704941595452581, 0.0], [2.056113675578163, 0.0, 0.0],
                  [2.334801053887512, 2.2098907810241193, 1.1102945033282747],
                  [1.7939716817080034, 5.590022495165984, 1.591200430607092],
                  [1.9546485996202374, 8.083819376591595, 1.136894348264025],
                  [2.056113675578163, 10.704941595452581, -1.6118267386385702e-17], [4.112227351156326, 0.0, 0.0],
                  [4.112227351156326, 2.6762353988631453, 8.059133693192851e-18],
                  [4.112227351156326, 5.352470797726291, 9.869592281269212e-34],
                  [4.112227351156326, 8.028706196589436, -8.059133693192851e-18],
                  [4.112227351156326, 10.704941595452581, -1.9739184562538424e-33]]
STRAIGHT_RIM_F = [[0, 5, 6, 1], [1, 6, 7, 2], [2, 7, 8, 3], [3, 8, 9, 4], [5, 10, 11, 6], [6, 11, 12, 7],
                  [7, 12, 13, 8], [8, 13, 14, 9]]
STRAIGHT_RIM_S = [0, 1, 2, 3, 4, 9, 10, 11, 12, 13, 14]


def test_cap_message_says_why_a_distance_within_tol_was_not_claimed():
    """The run ended at the cap with the estimate 2.9e-13 (tol 1e-6), held back by the check on a still-growing
    outlier force density, and its message said "estimated distance to the fixed point 2.92e-13 > tol 1e-06": a
    false statement. It now says the estimate is within tol and names the check that held the claim back."""
    net = ThrustNetwork(PolygonMesh.from_faces(np.array(STRAIGHT_RIM_V), STRAIGHT_RIM_F), STRAIGHT_RIM_S,
                        LoadCase(thickness=0.15559626329067322, unit_weight=10.704941595452581,
                                 point_loads=np.array([0.0] * 7 + [2.32624817] + [0.0, 0.0, 2.86505399] + [0.0] * 4)))
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = form_find(net, tol=1e-6, max_iters=3000, backend="splu")
    assert not r.converged and r.status in ("max_iters", "stalled", "diverged"), r.status
    assert r.residual_max_rel <= 1e-9                         # the last exact pair, as for every cap
    dist = float(r.history["distance"][-1])
    assert "> tol" not in r.message or dist > 1e-6, (dist, r.message)
    if r.status == "max_iters" and dist <= 1e-6:
        assert f"{dist:.3g} is within tol" in r.message and "still growing" in r.message, r.message


def test_non_convergence_returns_the_last_exact_pair(vault):
    seen = []

    def record(info):
        seen.append((info["iteration"], info["x"].copy(), info["w"].copy()))
        return False

    r = form_find(vault, max_iters=5, tol=1e-12, callback=record)
    assert not r.converged and r.status == "max_iters" and r.iterations == 5
    assert "did not converge in 5 iterations" in r.message and "raise --max-iters" in r.message
    k, x, w = seen[-1]
    assert k == 5
    assert np.array_equal(r.vertices, x) and np.array_equal(r.weights[r.active], w)  # the last pair, not mixed
    assert r.residual_max_rel <= 1e-9


def test_non_convergence_on_the_cli_is_exit_1_with_the_folder_whole(tmp_path, vault):
    out = tmp_path / "cap"
    assert main(solve_args(out, "--max-iters", "4", "--tol", "1e-12")) == 1
    res = assert_whole_folder_without_nan(out)
    assert res["converged"] is False and res["status"] == "max_iters" and res["iterations"] == 4
    assert "did not converge" in res["message"] and "did not converge" in (out / "report.html").read_text()
    saved = read_result_folder(out)
    direct = form_find(vault, max_iters=4, tol=1e-12)
    assert np.array_equal(saved["weights"], direct.weights)            # 17 significant digits: exact
    assert np.array_equal(np.load(out / "state.npz")["vertices"], direct.vertices)
    assert res["residual_max_rel"] <= 1e-9
    assert leftovers(tmp_path, "cap") == []


# ---------------------------------------------------------------------------------------------------- breakdown
def fail_factor_from(monkeypatch, k):
    """Make the k-th and every later factorisation fail as a singular matrix would."""
    original = LaplacianSystem.factor
    calls = {"n": 0}

    def factor(self, w):
        calls["n"] += 1
        if calls["n"] >= k:
            raise NumericalBreakdown("singular factorisation (injected)")
        return original(self, w)

    monkeypatch.setattr(LaplacianSystem, "factor", factor)
    return calls


def nan_solve_from(monkeypatch, k):
    """Make the backend's k-th and later solves return NaN (detected by LaplacianSystem.solve_free)."""
    from formfind import solvers
    original = solvers._Splu.solve
    calls = {"n": 0}

    def solve(self, rhs):
        calls["n"] += 1
        x = original(self, rhs)
        return np.full_like(x, np.nan) if calls["n"] >= k else x

    monkeypatch.setattr(solvers._Splu, "solve", solve)
    return calls


@pytest.mark.parametrize("inject", [fail_factor_from, nan_solve_from])
def test_breakdown_mid_run_is_reported_with_the_iteration(monkeypatch, vault, inject):
    inject(monkeypatch, 12)
    r = form_find(vault, tol=1e-12, backend="splu", accel="none")
    assert r.status == "breakdown" and not r.converged
    assert "numerical breakdown at iteration" in r.message
    k = int(r.message.split("numerical breakdown at iteration ")[1].split(":")[0])
    assert k == r.iterations + 1 and 5 <= k <= 12            # the iteration where it happened
    assert np.isfinite(r.vertices).all() and np.isfinite(r.weights).all()
    assert r.residual_max_rel <= 1e-9                         # the last good exact pair


def test_breakdown_never_reaches_the_output_files(monkeypatch, tmp_path):
    fail_factor_from(monkeypatch, 10)
    out = tmp_path / "broken"
    assert main(solve_args(out, "--tol", "1e-12", "--backend", "splu", "--accel", "none")) == 1
    res = assert_whole_folder_without_nan(out)
    assert res["status"] == "breakdown" and "numerical breakdown at iteration" in res["message"]
    assert res["residual_max_rel"] <= 1e-9


def test_breakdown_in_the_first_solve_leaves_nothing(monkeypatch, tmp_path, capsys, vault):
    fail_factor_from(monkeypatch, 1)
    with pytest.raises(NumericalBreakdown, match="iteration 0: the first solve failed") as info:
        form_find(vault)
    assert info.value.iteration == 0
    out = tmp_path / "first"
    assert main(solve_args(out)) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "numerical breakdown: iteration 0" in err and "Traceback" not in err
    assert not out.exists() and leftovers(tmp_path, "first") == []


def test_extreme_start_weights_are_detected(vault):
    """Weights so large that the network collapses: refused at iteration 0, never NaN."""
    w0 = np.where(vault.mesh.edges[:, 0] >= 0, 1.0, 0.0)
    w0[::3] = 1e300
    with pytest.raises(NumericalBreakdown, match="iteration 0"):
        form_find(vault, w0=w0)


def test_tiny_start_weights_do_not_fake_a_divergence(vault):
    r1 = form_find(vault, tol=1e-8)
    assert r1.converged
    w0 = np.ones(vault.mesh.n_edges)
    w0[np.flatnonzero(r1.active)[::2]] = 1e-300
    r = form_find(vault, tol=1e-8, w0=w0)
    assert np.isfinite(r.vertices).all() and r.residual_max_rel <= 1e-9
    assert r.status != "diverged", r.message


# ---------------------------------------------------------------------------------------------------- interrupt
def interrupt_callback_at(k):
    def cb(info):
        if info["iteration"] >= k:
            raise KeyboardInterrupt
        return False
    return cb


def test_interrupt_from_a_callback_propagates(vault):
    with pytest.raises(KeyboardInterrupt):
        form_find(vault, callback=interrupt_callback_at(3))


@pytest.fixture
def previous(tmp_path):
    out = tmp_path / "vault"
    assert main(solve_args(out)) == 0
    return out, snapshot(out)


def test_interrupted_run_keeps_the_previous_folder(monkeypatch, previous, tmp_path):
    out, before = previous
    real = thrust_mod.form_find
    monkeypatch.setattr(thrust_mod, "form_find",
                        lambda net, **kw: real(net, **dict(kw, callback=interrupt_callback_at(3))))
    assert main(solve_args(out, "--tol", "1e-10")) == 130
    assert snapshot(out) == before and leftovers(tmp_path, "vault") == []


@pytest.mark.parametrize("where", ["forces", "reactions", "result.json"])
def test_interrupt_inside_write_result_folder(monkeypatch, previous, tmp_path, where):
    out, before = previous
    import formfind.output as output

    def boom(*a, **k):
        raise KeyboardInterrupt

    if where == "forces":
        monkeypatch.setattr(output, "forces_csv", boom)
    elif where == "reactions":
        monkeypatch.setattr(output, "_reactions_csv", boom)
    else:
        real = output.atomic_write_text

        def write(path, text):
            if Path(path).name == "result.json":
                raise KeyboardInterrupt
            return real(path, text)
        monkeypatch.setattr(output, "atomic_write_text", write)
    assert main(solve_args(out, "--tol", "1e-9")) == 130
    assert snapshot(out) == before and leftovers(tmp_path, "vault") == []
    # and with no previous folder: nothing at all
    fresh = tmp_path / "fresh"
    assert main(solve_args(fresh)) == 130
    assert not fresh.exists() and leftovers(tmp_path, "fresh") == []


def test_interrupt_in_the_middle_of_one_file_write(monkeypatch, previous, tmp_path, vault):
    """Ctrl-C after a file's bytes are written but before its rename: neither a partial file nor a temp file."""
    out, before = previous
    real_fsync = os.fsync
    calls = {"n": 0}

    def fsync(fd):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    r = form_find(vault)
    with pytest.raises(KeyboardInterrupt):
        write_result_folder(r, out, pictures=False)
    assert calls["n"] == 2
    assert snapshot(out) == before and leftovers(tmp_path, "vault") == []
    # a single file written over: the old content survives
    from formfind.io import atomic_write_text
    target = out / "result.json"
    calls["n"] = 1
    with pytest.raises(KeyboardInterrupt):
        atomic_write_text(target, "{}")
    assert target.read_bytes() == before["result.json"] and leftovers(tmp_path, "vault") == []


# ---------------------------------------------------------------------------------------------------- resume
def test_resume_starts_from_the_saved_weights(tmp_path, vault):
    partial = tmp_path / "partial"
    assert main(solve_args(partial, "--max-iters", "4", "--tol", "1e-9")) == 1
    fresh, resumed = tmp_path / "fresh", tmp_path / "resumed"
    assert main(solve_args(fresh, "--tol", "1e-9")) == 0
    assert main(solve_args(resumed, "--tol", "1e-9", "--resume", str(partial))) == 0
    n_fresh = json.loads((fresh / "result.json").read_text())["iterations"]
    n_resumed = json.loads((resumed / "result.json").read_text())["iterations"]
    assert n_resumed < n_fresh, (n_resumed, n_fresh)
    # the resumed run's first state is the saved one (the pair solved together)
    saved = read_result_folder(partial)
    r = form_find(vault, tol=1e-9, w0=saved["weights"])
    dev0 = r.history["deviation"][0]
    assert abs(dev0 - saved["result"]["deviation_max"]) <= 1e-9 * max(1.0, dev0)
    # and a converged result resumes in a handful of iterations
    again = form_find(vault, tol=1e-9, w0=read_result_folder(fresh)["weights"])
    assert again.converged and again.iterations <= 12, again.iterations


def test_resume_with_another_mesh_is_refused(tmp_path, capsys):
    out = tmp_path / "small"
    assert main(solve_args(out)) == 0
    capsys.readouterr()
    code = main(["solve", "pavilion-vault", "--size", "200", "--resume", str(out), "-o", str(tmp_path / "x"),
                 "--quiet", "--no-pictures"])
    err = capsys.readouterr().err
    assert code == 2 and "resume with the same input" in err and not (tmp_path / "x").exists()


def test_resume_with_other_supports_or_edges_is_refused(tmp_path, capsys):
    """The pavilion vault's weights resumed on the cross vault (the same 10 x 10 grid, other supports) were refused
    as damaged ("must be finite and > 0 on the active edges ... start from the weights of an exact state"); the
    folder and the cause are named now. Another mesh of as many edges is named as such."""
    out = tmp_path / "pavilion"
    assert main(["solve", "pavilion-vault", "--size", "100", "-o", str(out), "--quiet", "--no-pictures"]) == 0
    for argv in (["solve", "cross-vault", "--size", "100"], ["perfect", "pavilion-vault", "--size", "100",
                                                             "--fixed", "corners"]):
        capsys.readouterr()
        assert main([*argv, "--resume", str(out), "-o", str(tmp_path / "x"), "--quiet", "--no-pictures"]) == 2
        err = capsys.readouterr().err
        assert (f"--resume {out}: the saved run held other vertices: 36 edges this run solves for have no force "
                f"density there (first: edge ") in err and "--supports, --fixed" in err, err
        assert not (tmp_path / "x").exists()
    # the vertices numbered otherwise: as many edges, other ones
    from formfind.io import write_obj
    from formfind.structures import load_structure
    mesh = load_structure("pavilion-vault", size=100).mesh
    perm = np.random.default_rng(1).permutation(mesh.n_vertices)
    faces = [[int(np.flatnonzero(perm == v)[0]) for v in f] for f in mesh.faces]
    write_obj(tmp_path / "renumbered.obj", type(mesh).from_faces(mesh.vertices[perm], faces))
    capsys.readouterr()
    assert main(["solve", str(tmp_path / "renumbered.obj"), "--resume", str(out), "-o", str(tmp_path / "x"),
                 "--quiet", "--no-pictures"]) == 2
    assert "the saved network's edges are not this mesh's" in capsys.readouterr().err
    assert main(["solve", "pavilion-vault", "--size", "100", "--resume", str(out), "-o", str(out), "--quiet",
                 "--no-pictures"]) == 0


def test_resume_from_damaged_weights_names_the_edge(tmp_path, capsys, vault):
    """A forces.csv whose force density is negative or NaN on an active edge was refused with "w0 must be (m,)
    finite and > 0 on the active edges", naming neither the edge nor the file it came from; the first such edge
    is named now, with its ends and value, and the edges with both ends held (whose values the solve never
    reads) are let pass."""
    import csv
    out = tmp_path / "saved"
    assert main(solve_args(out)) == 0
    rows = list(csv.reader(open(out / "forces.csv", newline="")))
    edges = np.array([[int(r[0]), int(r[1])] for r in rows[1:]])
    held = vault.support_mask
    active = np.flatnonzero(~(held[edges[:, 0]] & held[edges[:, 1]]))
    inactive = np.flatnonzero(held[edges[:, 0]] & held[edges[:, 1]])
    k = int(active[len(active) // 2])
    rows[1 + int(inactive[0])][2] = "nan"
    with open(out / "forces.csv", "w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    assert main(solve_args(tmp_path / "ok", "--resume", str(out))) == 0
    rows[1 + k][2] = "-2.5"
    with open(out / "forces.csv", "w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    capsys.readouterr()
    assert main(solve_args(tmp_path / "x", "--resume", str(out))) == 2
    err = capsys.readouterr().err
    assert f"edge {k} ({edges[k, 0]}, {edges[k, 1]}) has -2.5 (1 such edge)" in err and "--resume" in err, err
    assert not (tmp_path / "x").exists()
    with pytest.raises(OptionError, match=r"must be one per edge"):
        form_find(vault, w0=np.ones(3))


def test_resume_of_a_flat_input_starts_from_the_saved_weights():
    rng = np.random.default_rng(3)
    n = 7
    P = np.array([[x, y, 0.0] for x in np.linspace(0, 6, n) for y in np.linspace(0, 6, n)])
    F = [[i * n + j, (i + 1) * n + j, (i + 1) * n + j + 1, i * n + j + 1] for i in range(n - 1) for j in range(n - 1)]
    mesh = PolygonMesh.from_faces(P, F)
    inner = ~mesh.boundary_vertex_mask
    P[inner, :2] += rng.uniform(-0.25, 0.25, (int(inner.sum()), 2))
    net = ThrustNetwork(PolygonMesh.from_faces(P, F), np.flatnonzero(mesh.boundary_vertex_mask), LoadCase())
    # the plan's linear-precision jump would make the first run short already; resume is tested on the update
    a = form_find(net, rise=1.5, tol=1e-9, steady="off")
    assert a.converged and a.iterations > 10
    b = form_find(net, rise=1.5, tol=1e-9, w0=a.weights, steady="off")
    assert b.iterations <= 0.5 * a.iterations, (b.iterations, a.iterations)


# ---------------------------------------------------------------------------------------------------- determinism
TIME_KEYS = {"time_s", "timings", "command", "solver_time_s"}


def test_the_same_input_gives_bit_identical_results(tmp_path, vault):
    a = form_find(vault, tol=1e-9)
    b = form_find(vault, tol=1e-9)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.weights, b.weights)
    assert a.iterations == b.iterations
    outs = [tmp_path / "one", tmp_path / "two"]
    for out in outs:
        assert main(solve_args(out, "--tol", "1e-9")) == 0
    ja, jb = (json.loads((o / "result.json").read_text()) for o in outs)
    for j in (ja, jb):     # the steady-state search's (or claim check's) seconds are the one timing inside it
        (j.get("steady_state") or {}).pop("time_s", None)
    assert {k: v for k, v in ja.items() if k not in TIME_KEYS} == {k: v for k, v in jb.items() if k not in TIME_KEYS}
    for name in ("forces.csv", "reactions.csv", "network.obj", "vanishing_edges.csv", "force_diagram.obj"):
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name
    sa, sb = (np.load(o / "state.npz") for o in outs)
    assert np.array_equal(sa["vertices"], sb["vertices"]) and np.array_equal(sa["weights"], sb["weights"])
    assert np.array_equal(sa["vertices"], a.vertices) and np.array_equal(sa["weights"], a.weights)


def test_a_diverged_run_under_a_given_rise_is_told_a_larger_one():
    """A rise too low for the links' lengths diverges where the input's own heights converge (dome-tri at 1000
    vertices: --rise 1 and 2 diverge, its own 3.5 m converges), and the message advised 'add supports, or give a
    rise' to a run that had been given one. Without a rise the advice stays."""
    import warnings
    from formfind.structures import load_structure
    from formfind.thrust import _divergence_fix
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = form_find(load_structure("dome-tri"), rise=1.0)
    assert r.status == "diverged" and r.message.startswith("no equilibrium with finite forces"), r.message
    assert ("(add supports, a larger rise than 1 m (--rise; rise= in Python), or no rise (the input's heights))"
            in r.message), r.message
    assert r.residual_max_rel <= 1e-9
    assert _divergence_fix(None) == "add supports, or give a rise"
    assert _divergence_fix(2.5) == ("add supports, a larger rise than 2.5 m (--rise; rise= in Python), or no rise "
                                    "(the input's heights)")
