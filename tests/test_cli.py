"""The command line: exit codes, --json, atomic output folders, fast --help."""
from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from formfind.cli import main


def run(*args):
    return subprocess.run([sys.executable, "-m", "formfind", *args], capture_output=True, text=True, timeout=600)


def test_help_is_fast_and_lists_commands():
    t = time.perf_counter()
    p = run("--help")
    assert p.returncode == 0
    for cmd in ("demo", "solve", "perfect", "structures", "dual", "render"):
        assert cmd in p.stdout
    assert time.perf_counter() - t < 30  # generous: this is a smoke check, not a timing assertion


def test_solve_json_and_result_folder(tmp_path, capsys):
    out = tmp_path / "vault"
    code = main(["solve", "pavilion-vault", "--size", "120", "-o", str(out), "--json", "--no-pictures"])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["converged"] and summary["kind"] == "thrust"
    for f in ("result.json", "network.obj", "forces.csv", "reactions.csv", "vanishing_edges.csv",
              "force_diagram.obj", "force_diagram.svg", "diagrams.json", "airy.obj"):
        assert (out / f).exists(), f
    res = json.loads((out / "result.json").read_text())
    assert res["residual_max_rel"] <= 1e-9 and res["dual_closure_max"] <= 1e-9
    assert res["versions"]["numpy"] and res["command"].startswith("formfind solve")
    forces = np.genfromtxt(out / "forces.csv", delimiter=",", names=True)
    assert len(forces) == res["n_edges"]
    # dual rebuild
    assert main(["dual", str(out)]) == 0


def test_steady_option_jumps_or_not(tmp_path):
    """dome-tri stalls without the steady-state jump (exit 1) and converges with it (exit 0, result.json says
    where it jumped and how)."""
    off, on = tmp_path / "off", tmp_path / "on"
    assert main(["solve", "dome-tri", "--size", "150", "--steady", "off", "--backend", "splu", "--max-iters", "3000",
                 "-o", str(off), "--no-pictures", "--quiet"]) == 1
    assert main(["solve", "dome-tri", "--size", "150", "-o", str(on), "--no-pictures", "--quiet"]) == 0
    a, b = (json.loads((p / "result.json").read_text()) for p in (off, on))
    # which of the two honest non-convergence statuses it ends in depends on rounding (BLAS core type: with
    # OPENBLAS_CORETYPE=Haswell the stall is detected 361 iterations too late and the cap comes first)
    assert a["status"] in ("stalled", "max_iters") and not a["converged"]
    assert a["steady_state"] == {} and a["options"]["steady"] == "off"
    assert b["converged"] and b["method"].endswith("+steady") and b["steady_state"]["jumped_at"] >= 1
    assert b["steady_state"]["scale_mismatch"] <= 1e-6 and b["residual_max_rel"] <= 1e-9


def test_not_converged_is_exit_1_with_state_saved(tmp_path):
    out = tmp_path / "cap"
    code = main(["solve", "pavilion-vault", "--size", "120", "--max-iters", "3", "-o", str(out), "--no-pictures"])
    assert code == 1
    res = json.loads((out / "result.json").read_text())
    assert res["converged"] is False and res["status"] == "max_iters"
    assert res["residual_max_rel"] <= 1e-9  # the saved state is an exact pair


@pytest.mark.parametrize("args,needle", [
    (["solve", "no-such-structure"], "unknown structure"),
    (["solve", "pavilion-vault", "--size", "100", "--supports", "bogus:1"], "bogus"),
    (["solve", "pavilion-vault", "--size", "100", "--thickness", "-1"], "thickness"),
    (["solve", "pavilion-vault", "--size", "100", "--unit-weight", "0"], "total load"),
    (["perfect", "missing.obj"], "missing.obj"),
    # options that would be ignored are refused: the run would answer another question than the one asked
    (["solve", "pavilion-vault", "--size", "100", "--units", "mm"], "--units mm is the unit of a mesh file"),
    (["perfect", "dome-tri", "--size", "100", "--units", "cm"], "drop --units"),
    (["param", "dome-tri", "--size", "100", "--units", "mm"], "drop --units"),
    (["demo", "--units", "mm"], "unrecognized arguments: --units mm"),   # demo has no --units (catalogue)
    (["solve", "pavilion-vault", "--size", "100", "--method", "ipopt", "--accel", "none"], "drop --accel"),
    (["solve", "pavilion-vault", "--size", "100", "--method", "ipopt", "--steady", "off", "--record-iterates"],
     "drop --steady and --record-iterates"),
])
def test_bad_input_is_exit_2_one_line_no_folder(tmp_path, capsys, args, needle):
    out = tmp_path / "never"
    try:
        code = main(args + ["-o", str(out)])
    except SystemExit as exc:       # usage errors leave through argparse, as on the command line
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()
    assert not any(p.name.startswith(".never") for p in tmp_path.iterdir())


def test_out_of_memory_is_one_line_exit_2(tmp_path, capsys, monkeypatch):
    """``--size 1e12`` ended in numpy's _ArrayMemoryError traceback (7.28 TiB for the generator's grid). Exit 2,
    as CONTRACT.md has it for an input to change (exit 1 promises a saved state, and there is none)."""
    import formfind.structures as S

    def too_large(*args, **kwargs):
        raise MemoryError("Unable to allocate 7.28 TiB for an array with shape (1000000, 1000000) and data type "
                          "float64")
    monkeypatch.setattr(S, "load_structure", too_large)
    out = tmp_path / "never"
    assert main(["solve", "pavilion-vault", "--size", "1e12", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("formfind: error: out of memory: Unable to allocate 7.28 TiB") and "smaller --size" in err
    assert err.count("\n") == 1 and "Traceback" not in err and not out.exists()


def test_a_full_disk_is_one_line_and_the_previous_result_stays(tmp_path, capsys, monkeypatch):
    """A write that fails (here: no space left while forces.csv is written) ended in a raw OSError traceback;
    now one line naming the file and the likely causes, exit 2, and the previous result folder whole."""
    import errno

    import formfind.output as O

    out = tmp_path / "run"
    assert main(["solve", "pavilion-vault", "--size", "100", "-o", str(out), "--quiet", "--no-pictures"]) == 0
    before = sorted(p.name for p in out.iterdir())
    real_write = O.atomic_write_text

    def full_disk(path, text):
        if Path(path).name == "forces.csv":
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real_write(path, text)
    monkeypatch.setattr(O, "atomic_write_text", full_disk)
    capsys.readouterr()
    assert main(["solve", "pavilion-vault", "--size", "100", "-o", str(out), "--no-pictures"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[-1].startswith("formfind: error: ") and err[-1].endswith(
        "forces.csv: No space left on device; check the path, its permissions and the free disk space (nothing "
        "half-written was left)") and not any("Traceback" in line for line in err)
    assert sorted(p.name for p in out.iterdir()) == before and not list(tmp_path.glob(".run.*"))


def test_render_show_without_a_display_is_one_line_exit_2(tmp_path, capsys, monkeypatch):
    """``formfind render OUTDIR --show`` on a machine without a display ended in a NoDisplayError traceback."""
    import sys as _sys
    out = tmp_path / "vault"
    assert main(["solve", "pavilion-vault", "--size", "100", "-o", str(out), "--no-pictures", "--quiet"]) == 0
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.delitem(_sys.modules, "IPython", raising=False)
    capsys.readouterr()
    assert main(["render", str(out), "--show"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("formfind: error: show_iterations needs a display") and "Drop --show" in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_a_results_own_files_carry_its_supports_and_loads(tmp_path):
    """formfind's form diagram (COMPAS JSON) and network.vtp mark the supports and carry the loads; solving one
    of them took the outer boundary instead (a corner-supported cross vault came back supported all round, other
    loads). Now a file's marked supports and stored loads are used, and a converged result is its own funicular:
    solved again it stays put."""
    first = tmp_path / "corners"
    assert main(["solve", "cross-vault", "--size", "100", "--supports", "corners", "-o", str(first),
                 "--no-pictures", "--quiet"]) == 0
    before = json.loads((first / "result.json").read_text())
    for name in ("form_diagram.compas.json", "network.vtp"):
        out = tmp_path / name.split(".")[0]
        assert main(["solve", str(first / name), "-o", str(out), "--no-pictures", "--quiet"]) == 0
        again = json.loads((out / "result.json").read_text())
        assert again["n_supports"] == before["n_supports"] == 4
        assert again["total_load"] == pytest.approx(before["total_load"], rel=1e-12)
        assert again["deviation_max"] < 1e-6


def test_summary_line_gives_the_move_in_metres(tmp_path, capsys):
    """The one-line summary said "deviation_max 0.0161" (a fraction of the diagonal, easily read as metres)."""
    out = tmp_path / "vault"
    assert main(["solve", "pavilion-vault", "--size", "100", "-o", str(out), "--no-pictures"]) == 0
    line = capsys.readouterr().err.strip().splitlines()[-1]
    res = json.loads((out / "result.json").read_text())
    metres = res["deviation_max"] * res["bbox_diagonal"]
    assert f"deviation_max {res['deviation_max']:.3g} of the diagonal ({metres:.3g} m)" in line
    assert line.endswith(f" -> {out}")


def test_options_a_run_would_ignore_are_refused(tmp_path, capsys):
    """``--fixed-plan`` with ``--accel``, ``--steady``, ``--record-iterates`` or ``--resume`` (the QP runs no update),
    and ``--accel none --steady start`` (the plain update alone), dropped the option without a word."""
    base = ["solve", "pavilion-vault", "--size", "100", "--no-pictures", "-o", str(tmp_path / "x")]
    cases = [(["--fixed-plan", "--accel", "newton"], "--accel: an option of the multiplicative update, which "
                                                     "--fixed-plan does not run (it solves a convex QP for the "
                                                     "weights once): drop --accel, or drop --fixed-plan"),
             (["--fixed-plan", "--steady", "start", "--record-iterates"], "--steady, --record-iterates: options "
                                                                          "of the multiplicative update"),
             (["--fixed-plan", "--resume", str(tmp_path)], "--resume: an option of the multiplicative update"),
             (["--accel", "none", "--steady", "start"], "--steady start: the steady-state jump belongs to the "
                                                        "accelerated update, and --accel none runs the plain update "
                                                        "(eq. 8) alone")]
    for extra, needle in cases:
        capsys.readouterr()
        assert main([*base, *extra]) == 2
        err = capsys.readouterr().err
        assert needle in err and err.count("\n") == 1, err
        assert not (tmp_path / "x").exists()
    for extra in (["--fixed-plan"], ["--accel", "none", "--steady", "off"]):
        assert main([*base, *extra, "--quiet"]) == 0
    # perfect's --steady start: the linear-precision jump of planar meshes, under the accelerated update only
    perfect = ["perfect", "pavilion-vault", "--size", "100", "--no-pictures", "-o", str(tmp_path / "p")]
    for extra, needle in ((["--steady", "start"], "--steady start: the linear-precision jump is for planar meshes "
                                                  "(Algorithm 1, zero right-hand side), and pavilion-vault is in "
                                                  "space (eq. 9-10): drop --steady"),
                          (["--steady", "start", "--accel", "none"], "--steady start: the linear-precision jump "
                                                                     "belongs to the accelerated update")):
        capsys.readouterr()
        assert main([*perfect, *extra]) == 2
        assert needle in capsys.readouterr().err
        assert not (tmp_path / "p").exists()
    from formfind.io import write_obj
    from formfind.structures import load_structure
    plan = load_structure("pavilion-vault", size=100).mesh
    flat = plan.with_vertices(np.column_stack([plan.vertices[:, :2], np.zeros(plan.n_vertices)]))
    write_obj(tmp_path / "flat.obj", flat)
    assert main(["perfect", str(tmp_path / "flat.obj"), "--steady", "start", "--no-pictures", "--quiet", "-o",
                 str(tmp_path / "p")]) == 0


def test_summary_line_says_when_nothing_is_written(tmp_path, capsys, monkeypatch):
    """Without -o, solve and perfect printed the summary and wrote nothing, and said nothing of it."""
    monkeypatch.chdir(tmp_path)
    for command in ("solve", "perfect"):
        assert main([command, "pavilion-vault", "--size", "100", "--no-pictures"]) == 0
        line = capsys.readouterr().err.strip().splitlines()[-1]
        assert line.endswith("; nothing written (-o OUTDIR writes the result folder)"), line
    assert not list(tmp_path.iterdir())


def test_size_with_a_mesh_file_is_refused(tmp_path, capsys):
    """``--size`` was silently ignored for a mesh file (it sets a generated structure's vertex count)."""
    from formfind.io import write_obj
    from formfind.structures import load_structure
    mesh_path = tmp_path / "vault.obj"
    write_obj(mesh_path, load_structure("pavilion-vault", size=100).mesh)
    for command in ("solve", "perfect", "param"):
        out = tmp_path / f"never-{command}"
        assert main([command, str(mesh_path), "--size", "300", "-o", str(out)]) == 2
        err = capsys.readouterr().err
        assert "--size 300" in err and "vault.obj is a mesh file" in err and err.count("\n") == 1
        assert not out.exists()


def test_a_files_declared_unit_is_named_and_units_reads_it(tmp_path, capsys):
    """A DXF drawn in millimetres. Without --units it is read in metres, --units' default in CONTRACT.md (a 10 km
    vault), and the warning told the user to omit the --units they had not given; it now names the declared unit
    and the option that reads it, on stderr and in result.json. With --units mm it is the 10 m vault."""
    ezdxf = pytest.importorskip("ezdxf")
    from formfind.structures import load_structure
    mesh = load_structure("pavilion-vault", size=100).mesh
    doc = ezdxf.new("R2010")
    doc.units = 4  # millimetres
    msp = doc.modelspace()
    for face in mesh.faces:
        corners = [tuple(float(c) for c in mesh.vertices[i] * 1000.0) for i in face]
        msp.add_3dface(corners + corners[-1:] * (4 - len(corners)))
    path = tmp_path / "vault_mm.dxf"
    doc.saveas(path)
    extent = np.ptp(mesh.vertices[:, :2], axis=0)
    for command in ("solve", "perfect"):
        out = tmp_path / command
        assert main([command, str(path), "--units", "mm", "-o", str(out), "--no-pictures", "--quiet"]) == 0
        assert "declares" not in capsys.readouterr().err
        saved = np.load(out / "state.npz")["vertices"]
        assert np.allclose(np.ptp(saved[:, :2], axis=0), extent, rtol=0.05)
        written = json.loads((out / "result.json").read_text())       # CONTRACT.md: outputs record the units
        assert written["input_units"] == "mm" and written["units"]["length"] == "m"
    for args in ([], ["--units", "m"]):           # the default and the same unit given: read in m, said so
        out = tmp_path / f"in-metres{len(args)}"
        assert main(["perfect", str(path), *args, "-o", str(out), "--no-pictures"]) == 0
        said = "declares its lengths in mm, but they are read in m (--units m; m where --units is not given); " \
               "give --units mm to read them as the file declares"
        assert said in capsys.readouterr().err
        written = json.loads((out / "result.json").read_text())
        assert sum(said in w for w in written["warnings"]) == 1             # not on stderr alone (README)
        assert written["input_units"] == "m"
        saved = np.load(out / "state.npz")["vertices"]
        assert np.allclose(np.ptp(saved[:, :2], axis=0), 1000.0 * extent, rtol=0.05)


def test_size_takes_the_benchmark_notation(tmp_path):
    """``--size 1e3`` (as ``bench --sizes 1e3`` reads it) was an argparse error; it is the count 1000."""
    import argparse
    from formfind.options import vertex_count
    assert vertex_count("1e3") == vertex_count("1000") == 1000 and vertex_count("2.5e2") == 250
    with pytest.raises(argparse.ArgumentTypeError, match="not a whole vertex count"):
        vertex_count("inf")
    for size, needle in (("1.5", "'1.5' is not a whole vertex count"), ("1e3x", "'1e3x' is not a vertex count")):
        p = run("solve", "pavilion-vault", "--size", size, "-o", str(tmp_path / "never"))
        assert p.returncode == 2 and needle in p.stderr and "Traceback" not in p.stderr
        assert not (tmp_path / "never").exists()
    a, b = tmp_path / "a", tmp_path / "b"
    for out, size in ((a, "1e3"), (b, "1000")):
        assert main(["solve", "pavilion-vault", "--size", size, "--max-iters", "2", "-o", str(out), "--no-pictures",
                     "--quiet"]) == 1
    ra, rb = (json.loads((o / "result.json").read_text()) for o in (a, b))
    assert ra["n_vertices"] == rb["n_vertices"] and ra["deviation_max"] == rb["deviation_max"]


def test_usage_error_is_exit_2():
    p = run("solve")
    assert p.returncode == 2 and "error" in p.stderr


@pytest.mark.parametrize("argv,hint", [
    (["solv", "pavilion-vault"], "invalid choice: 'solv' (choose from 'demo', "),
    (["solve", "pavilion-vault", "--thinkness", "0.2"], "unrecognized arguments: --thinkness 0.2 (did you mean "
                                                        "'--thickness'?)"),
    (["solve", "pavilion-vault", "--accel", "andersen"], "(did you mean 'anderson'?)"),
    (["bench", "--sises", "1e3"], "(did you mean '--sizes'?)"),
    # the subcommand's own options: sweep was told "(did you mean '--no-pictures'?)" for --no-pictures itself
    (["sweep", "s.toml", "-o", "x", "--no-pictures"], "--no-pictures (did you mean '--no-plots'?)"),
    (["solve", "arch", "--no-plots"], "--no-plots (did you mean '--no-pictures'?)"),
    (["structures", "--tol", "1"], "--tol 1 (--tol is an option of demo, perfect, solve"),
])
def test_a_mistyped_command_option_or_choice_gets_the_nearest(argv, hint, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and err.count("\n") == 1 and hint in err, err
    if argv[0] == "solv":
        assert err.endswith("(did you mean 'solve'?) (see formfind --help)\n")


def test_perfect_on_a_planar_mesh(tmp_path):
    from formfind.io import write_obj
    V = np.array([[0, 0, 0], [2, 0, 0], [2, 2, 0], [0, 2, 0], [1, 1.2, 0]], dtype=float)
    F = [[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]]
    write_obj(tmp_path / "m.obj", (V, F))
    out = tmp_path / "p"
    assert main(["perfect", str(tmp_path / "m.obj"), "-o", str(out), "--tol", "1e-9", "--no-pictures"]) == 0
    res = json.loads((out / "result.json").read_text())
    assert res["kind"] == "perfect" and res["perfect_laplacian_exists"] in ("strict", "nonnegative", "none")
    assert res["residual_max_rel"] <= 1e-9


def test_demo_writes_a_picture(tmp_path):
    out = tmp_path / "demo"
    assert main(["demo", "--size", "150", "-o", str(out)]) == 0
    assert (out / "network.png").stat().st_size > 1000


def test_record_iterates_feeds_the_viewer(tmp_path):
    out = tmp_path / "it"
    assert main(["solve", "pavilion-vault", "--size", "100", "--record-iterates", "-o", str(out),
                 "--no-pictures", "--quiet"]) == 0
    its = np.load(out / "iterates.npz")["iterates"]
    res = json.loads((out / "result.json").read_text())
    assert its.shape[0] == res["iterations"] + 2  # the input, the first solve (w = 1), then every iterate
    state = np.load(out / "state.npz")
    np.testing.assert_array_equal(its[-1], state["vertices"])
    assert "iterates.npz" in res["files"]


def test_mesh_warnings_are_one_line_each_on_stderr(tmp_path):
    """A warning raised while reading (an unreferenced vertex) shows once, as ``warning: FILE: ...``, for every
    command: ``perfect`` printed it twice, once in Python's two-line form with a source line of formfind's own."""
    obj = tmp_path / "extra.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 0\nv 9 9 9\n"
                   "f 1 2 5\nf 2 3 5\nf 3 4 5\nf 4 1 5\n")
    for args in (["perfect", str(obj)], ["solve", str(obj), "--rise", "0.2"]):
        p = run(*args, "-o", str(tmp_path / args[0]), "--no-pictures")
        assert p.returncode == 0, p.stderr
        lines = [s for s in p.stderr.splitlines() if "unreferenced" in s]
        assert lines == [f"warning: {obj}: 1 unreferenced vertices (first: 5) are kept as inert vertices"], p.stderr
        assert "FormfindWarning" not in p.stderr and "formfind/" not in p.stderr
    quiet = run("perfect", str(obj), "-o", str(tmp_path / "q"), "--no-pictures", "--quiet")
    assert quiet.returncode == 0 and quiet.stderr == ""


def test_perfect_takes_a_catalogue_name(tmp_path):
    """``formfind perfect dome-tri --size N`` uses the structure's mesh (it said "no such file"); the same as the
    mesh written out and read back as a file."""
    from formfind.io import write_obj
    from formfind.structures import load_structure
    assert main(["perfect", "dome-tri", "--size", "120", "-o", str(tmp_path / "named"), "--no-pictures",
                 "--quiet"]) == 0
    mesh = load_structure("dome-tri", size=120).mesh
    write_obj(tmp_path / "dome.obj", mesh)
    assert main(["perfect", str(tmp_path / "dome.obj"), "-o", str(tmp_path / "file"), "--no-pictures",
                 "--quiet"]) == 0
    a, b = (np.load(tmp_path / d / "state.npz") for d in ("named", "file"))
    np.testing.assert_allclose(a["vertices"], b["vertices"], atol=1e-12)
    np.testing.assert_allclose(a["weights"], b["weights"], rtol=1e-9)


def test_dual_refuses_a_spatial_perfect_laplacian(tmp_path, capsys):
    """A perfect Laplacian in space solves L x = (the input's mean-curvature normal), so its plan is not in
    equilibrium: the result folder has no force diagram, and ``formfind dual`` used to draw one anyway (closure
    0.08) and write that into result.json. It is refused (exit 2, result.json untouched); a planar one closes."""
    spatial, planar = tmp_path / "spatial", tmp_path / "planar"
    assert main(["perfect", "dome-tri", "--size", "120", "-o", str(spatial), "--no-pictures", "--quiet"]) == 0
    before = (spatial / "result.json").read_text()
    capsys.readouterr()
    assert main(["dual", str(spatial)]) == 2
    err = capsys.readouterr().err
    assert "perfect Laplacian of a mesh in space" in err and err.count("\n") == 1
    assert (spatial / "result.json").read_text() == before and not (spatial / "force_diagram.obj").exists()
    g = np.linspace(0.0, 1.0, 5)
    lines = [f"v {x} {y} 0" for y in g for x in g]
    lines += [f"f {5 * j + i + 1} {5 * j + i + 2} {5 * j + i + 7} {5 * j + i + 6}" for j in range(4) for i in range(4)]
    (tmp_path / "grid.obj").write_text("\n".join(lines) + "\n")
    assert main(["perfect", str(tmp_path / "grid.obj"), "-o", str(planar), "--no-pictures", "--quiet"]) == 0
    assert main(["dual", str(planar), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["dual_closure_max"] <= 1e-12


def test_solve_reads_what_perfect_reads(tmp_path, capsys):
    """``solve`` took any suffix outside its own list (meshio's Abaqus ``.inp``, a file without a suffix) for a
    catalogue name ("unknown structure 'vault.inp'") while ``perfect`` read the same file: both now read it (or
    name the suffix they cannot read)."""
    meshio = pytest.importorskip("meshio")
    from formfind.structures import load_structure
    st = load_structure("pavilion-vault", size=100)
    quads = np.vstack([f for f in st.mesh.faces if len(f) == 4])
    assert len(quads) == st.mesh.n_faces
    p = tmp_path / "vault.inp"
    meshio.write(str(p), meshio.Mesh(st.mesh.vertices, [("quad", quads)]), file_format="abaqus")
    out = tmp_path / "inp"
    assert main(["solve", str(p), "-o", str(out), "--no-pictures", "--quiet"]) == 0
    assert json.loads((out / "result.json").read_text())["converged"] is True
    bare = tmp_path / "vault"
    bare.write_text("v 0 0 0\n")
    capsys.readouterr()
    assert main(["solve", str(bare), "-o", str(tmp_path / "never"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "unknown mesh file suffix '(none)'" in err and str(bare) in err and "unknown structure" not in err


def test_dual_and_render_keep_the_folder_whole(tmp_path, capsys):
    """`formfind dual` rebuilt form_diagram.compas.json with pz = 0 and zero reactions at every vertex (it did
    not pass the run's loads), and result.json's manifest missed the two COMPAS documents solve writes and the
    picture render adds. Now the loads are kept in state.npz (for folders without them: network.vtp's), the
    rebuilt documents are byte-identical, and the manifest is what the folder holds."""
    out = tmp_path / "vault"
    assert main(["solve", "pavilion-vault", "--size", "100", "-o", str(out), "--no-pictures", "--quiet"]) == 0

    def manifest():
        listed = json.loads((out / "result.json").read_text())["files"]
        assert listed == sorted(f.name for f in out.iterdir()), listed
        return listed

    assert {"form_diagram.compas.json", "force_diagram.compas.json"} <= set(manifest())
    before = {f: (out / f).read_bytes() for f in ("form_diagram.compas.json", "force_diagram.compas.json",
                                                  "force_diagram.obj", "diagrams.json")}
    doc = json.loads(before["form_diagram.compas.json"])
    assert sum(v["pz"] for v in doc["data"]["vertex"].values()) > 0
    assert main(["dual", str(out), "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    assert {f: (out / f).read_bytes() for f in before} == before
    # a folder written before state.npz kept the loads: network.vtp's point data gives the same documents
    state = dict(np.load(out / "state.npz"))
    np.savez(out / "state.npz", **{k: v for k, v in state.items() if k != "loads"})
    (out / "form_diagram.compas.json").write_text("{}")
    assert main(["dual", str(out), "--quiet"]) == 0
    assert (out / "form_diagram.compas.json").read_bytes() == before["form_diagram.compas.json"]
    # ... and without it the COMPAS documents are left as they are, and the message says so
    (out / "network.vtp").unlink()
    (out / "form_diagram.compas.json").write_text("{}")
    assert main(["dual", str(out)]) == 0
    assert "left as they were" in capsys.readouterr().err
    assert (out / "form_diagram.compas.json").read_text() == "{}"
    assert main(["render", str(out), "--view", "top", "--json"]) == 0
    picture = json.loads(capsys.readouterr().out)["picture"]
    assert picture.endswith("network_top.png") and "network_top.png" in manifest()
    assert 'src="network_top.png"' in (out / "report.html").read_text()     # the report shows it too


def test_diagrams_option_leaves_out_the_bulky_duals_of_large_networks(tmp_path, capsys, monkeypatch):
    """A planar perfect Laplacian of 1e6 vertices took 276 s through `formfind perfect`, 42 s of it the solve and
    221 s the result folder: 2.4 GB, force_diagram.svg 370 MB and the two COMPAS documents 1 GB of it. Now
    `--diagrams auto` (the default) leaves those three out above LEAN_DIAGRAMS_EDGES edges and says so (stderr,
    result.json, report.html), `formfind dual` writes them and drops the warning, `--diagrams all` writes them
    at any size and `--diagrams none` writes no dual file (dual_closure_max null)."""
    from formfind import output
    monkeypatch.setattr(output, "LEAN_DIAGRAMS_EDGES", 100)    # the 100-vertex vault has 180 edges
    bulky = {"force_diagram.svg", "form_diagram.compas.json", "force_diagram.compas.json"}
    kept = {"force_diagram.obj", "diagrams.json", "airy.obj", "force_diagram.vtp"}
    base = ["solve", "pavilion-vault", "--size", "100", "--no-pictures"]

    def folder(name, *extra):
        out = tmp_path / name
        assert main(base + ["-o", str(out), *extra]) == 0
        doc = json.loads((out / "result.json").read_text())
        assert doc["files"] == sorted(f.name for f in out.iterdir())
        return out, doc, capsys.readouterr().err

    out, doc, err = folder("auto")
    assert kept <= set(doc["files"]) and not bulky & set(doc["files"])
    note = [w for w in doc["warnings"] if w.startswith(output.LEAN_DIAGRAMS_WARNING)]
    assert len(note) == 1 and "180 edges, over 100" in note[0] and "formfind dual" in note[0]
    assert "warning: force_diagram.svg and the COMPAS documents" in err
    assert "COMPAS documents" in (out / "report.html").read_text()
    assert doc["dual_closure_max"] is not None
    assert main(["dual", str(out), "--quiet"]) == 0
    doc = json.loads((out / "result.json").read_text())
    assert bulky | kept <= set(doc["files"]) == {f.name for f in out.iterdir()}
    assert not [w for w in doc["warnings"] if w.startswith(output.LEAN_DIAGRAMS_WARNING)]
    assert "COMPAS documents" not in (out / "report.html").read_text()

    _, doc, err = folder("all", "--diagrams", "all")
    assert bulky | kept <= set(doc["files"]) and "COMPAS documents" not in err

    _, doc, _ = folder("none", "--diagrams", "none")
    assert not (bulky | kept) & set(doc["files"]) and doc["dual_closure_max"] is None

    with pytest.raises(SystemExit) as exc:      # a usage error: argparse's exit 2
        main(base + ["-o", str(tmp_path / "never"), "--diagrams", "some"])
    assert exc.value.code == 2 and "--diagrams" in capsys.readouterr().err and not (tmp_path / "never").exists()
    from formfind.errors import OptionError
    from formfind.structures import load_structure
    from formfind.thrust import form_find
    with pytest.raises(OptionError, match="diagrams='svg' is not one of auto, all, none"):
        output.write_result_folder(form_find(load_structure("pavilion-vault", size=100)), tmp_path / "py",
                                   diagrams="svg")
    assert not (tmp_path / "py").exists()


def test_csv_files_as_the_row_loop_wrote_them():
    """forces.csv, reactions.csv and vanishing_edges.csv, formatted by one %-operation over all rows, are the text
    the row-by-row loop wrote (ints, repr floats), here on a dome whose compression-only state drops edges; the
    floats read back bit for bit."""
    from formfind.output import _reactions_csv, _vanishing_csv, forces_csv
    from formfind.structures import load_structure
    from formfind.thrust import form_find
    res = form_find(load_structure("dome-tri", size=150))
    assert len(res.vanishing_edges) > 0
    e, fr = res.edges, res.forces
    rows = [f"{e[k, 0]},{e[k, 1]},{float(fr['force_density'][k])!r},{float(fr['force'][k])!r},"
            f"{float(fr['horizontal_force'][k])!r}" for k in range(len(e))]
    assert forces_csv(res) == "\n".join(["i,j,force_density,force,horizontal_force"] + rows) + "\n"
    rows = [f"{res.edges[k][0]},{res.edges[k][1]},{float(res.weights[k])!r}" for k in res.vanishing_edges]
    assert _vanishing_csv(res) == "\n".join(["i,j,force_density"] + rows) + "\n"
    rows = [f"{s},{float(r[0])!r},{float(r[1])!r},{float(r[2])!r}" for s, r in zip(res.supports.tolist(),
                                                                                 res.reactions)]
    assert _reactions_csv(res) == "\n".join(["i,rx,ry,rz"] + rows) + "\n"
    back = np.loadtxt(forces_csv(res).splitlines()[1:], delimiter=",")
    np.testing.assert_array_equal(back[:, 2], fr["force_density"])


def test_perfect_fixed_rule_also_named_supports(tmp_path, capsys):
    """`formfind perfect --fixed RULE` (default boundary-all, CONTRACT.md) is also `--supports RULE`, the name the
    other commands share; both give the same run."""
    runs = {}
    half = "box:-5,-5,-1,5,0,10"        # the vertices with y <= 0: 28 of the 7 x 7 grid
    for name, extra in (("default", []), ("fixed", ["--fixed", half]), ("supports", ["--supports", half])):
        out = tmp_path / name
        assert main(["perfect", "pavilion-vault", "--size", "49", *extra, "-o", str(out), "--no-pictures",
                     "--quiet"]) == 0
        runs[name] = json.loads((out / "result.json").read_text())
    assert runs["default"]["n_fixed"] == 24                    # the 7 x 7 grid's boundary
    assert runs["fixed"]["n_fixed"] == runs["supports"]["n_fixed"] == 28
    a, b = (np.genfromtxt(tmp_path / n / "forces.csv", delimiter=",", names=True) for n in ("fixed", "supports"))
    assert np.array_equal(a["force_density"], b["force_density"])
    # both names with different rules: the last one was kept silently (--fixed corners --supports outer held the
    # outer boundary); refused now. The same rule twice is one rule.
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:
        main(["perfect", "pavilion-vault", "--size", "49", "--fixed", "corners", "--supports", half,
              "-o", str(tmp_path / "both"), "--no-pictures"])
    assert exc.value.code == 2 and not (tmp_path / "both").exists()
    assert (f"formfind: error: --fixed and --supports are one option, given twice: 'corners' and '{half}'; give one "
            f"rule (combine rules with +, e.g. corners+{half})") in capsys.readouterr().err
    assert main(["perfect", "pavilion-vault", "--size", "49", "--fixed", half, "--supports", half,
                 "-o", str(tmp_path / "same"), "--no-pictures", "--quiet"]) == 0


def test_up_y_solves_a_y_up_file_as_the_z_up_one(tmp_path, capsys):
    """solve, perfect, param, assess and compare take --up y for a y-up mesh file: the same network as the file
    drawn z up (bit-identical here), result.json records input_up; --up with a catalogue name is exit 2."""
    from formfind import formats as F
    from formfind.output import read_result_folder
    from formfind.structures import load_structure

    mesh = load_structure("pavilion-vault", size=100).mesh
    v = mesh.vertices
    y_up = F.write_any(tmp_path / "y_up.obj", mesh, np.column_stack([v[:, 0], v[:, 2], -v[:, 1]]))
    z_up = F.write_any(tmp_path / "z_up.obj", mesh)
    runs = {}
    for name, path, extra in (("y", y_up, ["--up", "y"]), ("z", z_up, [])):
        out = tmp_path / f"solve_{name}"
        assert main(["solve", str(path), *extra, "-o", str(out), "--no-pictures", "--quiet"]) == 0
        runs[name] = read_result_folder(out)
    np.testing.assert_array_equal(runs["y"]["vertices"], runs["z"]["vertices"])
    assert runs["y"]["result"]["input_up"] == "y" and runs["z"]["result"]["input_up"] == "z"
    for command in (["perfect"], ["param"], ["assess", "--thickness", "0.3"]):
        assert main([*command, str(y_up), "--up", "y", "-o", str(tmp_path / command[0]), "--no-pictures",
                     "--quiet"]) in (0, 1)
    assert main(["compare", str(y_up), "--up", "y", "--methods", "update", "-o", str(tmp_path / "cmp"),
                 "--quiet"]) == 0
    row = json.loads((tmp_path / "cmp" / "comparison.json").read_text())["rows"][0]
    assert "Every structure with mesh files read in m, mesh files read y up." in \
        (tmp_path / "cmp" / "comparison.md").read_text()
    assert row["rise"] == pytest.approx(runs["z"]["result"]["rise"], rel=1e-12)
    capsys.readouterr()
    for command in (["solve", "pavilion-vault"], ["compare", "pavilion-vault"]):
        assert main([*command, "--up", "y", "-o", str(tmp_path / "never")]) == 2
        assert "drop --up" in capsys.readouterr().err and not (tmp_path / "never").exists()


_MODULE_ARGV = {"param": ["dome-tri"], "sweep": ["sweep.toml"], "compare": ["arch"], "schema": ["--write", "DIR"],
                "assess": ["arch", "--thickness", "0.3"], "bench": []}


@pytest.mark.parametrize("module", sorted(_MODULE_ARGV))
@pytest.mark.parametrize("fault, code, needle", [
    (OSError(28, "No space left on device", "x/forces.csv"), 2,
     "error: x/forces.csv: No space left on device; check the path"),
    (MemoryError("Unable to allocate 7.28 TiB"), 2, "error: out of memory: Unable to allocate 7.28 TiB"),
    (KeyboardInterrupt(), 130, "interrupted"),
])
def test_every_python_m_entry_point_keeps_the_commands_contract(module, fault, code, needle, tmp_path, capsys,
                                                                 monkeypatch):
    """``python -m formfind.schema --write FILE`` ended in a raw FileExistsError traceback (exit 1), and
    ``python -m formfind.param / sweep / compare / assess`` turned only bad input into one line: a failed write,
    an exhausted memory or (for some) Ctrl-C was a traceback. Every ``python -m formfind.X`` now runs through
    ``formfind.cli.run_command``, as ``formfind X`` does: the same one-line messages and exit codes."""
    import importlib
    mod = importlib.import_module(f"formfind.{module}")

    def failing_main(args):
        raise fault
    monkeypatch.setattr(mod, "main", failing_main)
    argv = [str(tmp_path / "schema") if a == "DIR" else a for a in _MODULE_ARGV[module]]
    if module != "schema":
        argv += ["-o", str(tmp_path / "out")]
    capsys.readouterr()
    assert mod._module_main(argv) == code
    err = capsys.readouterr().err
    assert err.startswith("formfind") and needle in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_python_m_schema_write_onto_a_file_is_one_line(tmp_path):
    """``--write`` naming a file (or a folder below one) was a raw FileExistsError / NotADirectoryError
    traceback from ``python -m formfind.schema`` and a generic "File exists" line from ``formfind schema``;
    now both name the file and the option, exit 2; a folder holding other files is written into, beside them."""
    afile = tmp_path / "notes.txt"
    afile.write_text("mine")
    for target, needle in ((afile, "exists and is not a directory; choose another --write DIR"),
                           (afile / "schema", "notes.txt is a file, not a folder; choose another --write DIR")):
        proc = subprocess.run([sys.executable, "-m", "formfind.schema", "--write", str(target)], capture_output=True,
                              text=True, timeout=120)
        assert proc.returncode == 2 and proc.stderr.startswith("formfind schema: error: ")
        assert needle in proc.stderr and proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert afile.read_text() == "mine"
    assert main(["schema", "--write", str(tmp_path), "--quiet"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt", "result.schema.json", "spec.schema.json"]


def test_python_m_assess_records_its_whole_command(tmp_path):
    """``python -m formfind.assess arch ...`` recorded ``formfind assess --thickness ...`` in assess.json: it
    sliced ``sys.argv[2:]``, which drops the structure there (and records pytest's argv in-process)."""
    from formfind.assess import _module_main
    out = tmp_path / "a"
    argv = ["arch", "--thickness", "0.3", "--pattern", "fixed", "-o", str(out), "--no-pictures", "--quiet"]
    assert _module_main(argv) == 0
    assert json.loads((out / "assess.json").read_text())["command"] == "formfind assess " + " ".join(argv)


def test_perfect_says_when_it_does_not_hold_the_supports_a_file_marks(tmp_path, capsys):
    """``formfind perfect`` holds every boundary vertex by default (CONTRACT.md) and silently left free the
    supports a file marks (COMPAS ``is_support``, ``.sss`` pinned, ``.vtp`` ``fixed``), which ``formfind solve``
    holds: a barrel vault's form diagram, solved on two sides, was read back by perfect with all four held and no
    word. Now a warning says which differ and how to hold them (it reaches result.json); none where the file's
    marks are the boundary or ``--fixed`` is given."""
    barrel, square = tmp_path / "barrel", tmp_path / "square"
    # the vault on two sides is a near-mechanism whose update converges or stalls (exit 1, the folder written all
    # the same) with a change of the loads in the 16th digit (thickness 0.1 * (1 + 2e-16)); its file is what counts
    for out, extra, codes in ((barrel, ["--supports", "box:-5,-5,-1,5,-4.9,1+box:-5,4.9,-1,5,5,1"], (0, 1)),
                              (square, [], (0,))):
        assert main(["solve", "pavilion-vault", "--size", "64", *extra, "-o", str(out), "--no-pictures",
                     "--quiet"]) in codes
    capsys.readouterr()
    again = tmp_path / "again"
    quick = ["--max-iters", "20", "--no-pictures"]      # the warning, not the perfect Laplacian, is tested here
    assert main(["perfect", str(barrel / "form_diagram.compas.json"), "-o", str(again), *quick]) in (0, 1)
    err = capsys.readouterr().err
    assert ("form_diagram.compas.json: the file marks 16 vertices as supports (formfind solve holds them), while "
            "perfect holds every boundary vertex by default (CONTRACT.md): 12 unmarked boundary vertices held "
            "(first: 8); to hold the file's supports instead give --fixed with their indices (0,1,2,...)") in err
    assert "--fixed file:PATH" in err and err.count("the file marks") == 1
    assert any("the file marks 16 vertices" in w for w in json.loads((again / "result.json").read_text())["warnings"])
    for argv in (["perfect", str(square / "form_diagram.compas.json")],
                 ["perfect", str(barrel / "form_diagram.compas.json"), "--fixed", "boundary-all"]):
        assert main([*argv, "-o", str(tmp_path / "quiet"), *quick]) in (0, 1)
        assert "the file marks" not in capsys.readouterr().err
    import os
    shared = Path(os.environ.get("FORMFIND_SHARED") or Path(__file__).resolve().parents[2] / "shared")
    pillar = shared / "corpus" / "selfsupporting-sss" / "vault-pillar.sss"
    if pillar.is_file():     # 16 pinned of 40 boundary vertices
        assert main(["perfect", str(pillar), "-o", str(tmp_path / "pillar"), *quick]) in (0, 1)
        assert "the file marks 16 vertices as supports" in capsys.readouterr().err


def test_a_sweep_spec_or_a_result_record_given_to_solve_says_what_it_is(tmp_path, capsys):
    """``formfind solve sweep.toml`` said "field 'base' is not a spec field"; ``formfind solve OUT/result.json``
    said "is JSON but not a COMPAS mesh". Each now says what the file is and what to run instead (exit 2)."""
    spec = tmp_path / "sweep.toml"
    spec.write_text('[base]\nstructure = "cross-vault"\nsize = 60\n[parameters]\nthickness = [0.1, 0.2]\n')
    out = tmp_path / "run"
    assert main(["solve", "pavilion-vault", "--size", "64", "-o", str(out), "--no-pictures", "--quiet"]) == 0
    capsys.readouterr()
    for argv, needle in (
            (["solve", str(spec)], f"{spec} is a sweep spec ([base] / [parameters]), not a structure spec: run it "
                                   f"with formfind sweep {spec} -o OUTDIR"),
            (["perfect", str(spec)], "is a sweep spec"),
            (["solve", str(out / "result.json")], f"result.json: is a formfind result record, not a mesh: give the "
                                                  f"geometry its folder holds ({out / 'network.obj'};"),
            (["solve", str(out / "result.json")], f"--resume {out}")):
        assert main([*argv, "-o", str(tmp_path / "never"), "--no-pictures"]) == 2
        err = capsys.readouterr().err
        assert needle in err and err.count("\n") == 1, err
    assert not (tmp_path / "never").exists()


def test_perfect_on_a_closed_mesh_holds_the_supports_the_file_marks(tmp_path, capsys):
    """A closed mesh has no boundary to hold (perfect's default, CONTRACT.md): ``formfind perfect`` asked for
    ``--fixed`` even where the file marks supports. It holds those now, with a warning; ``--fixed`` still wins, and
    a closed mesh that marks nothing still asks for it."""
    pv = pytest.importorskip("pyvista")
    sphere = pv.Sphere(radius=2.0, theta_resolution=16, phi_resolution=10).triangulate().clean()
    bottom = sphere.points[:, 2] < -1.2
    sphere.point_data["fixed"] = bottom.astype(np.uint8)
    path = tmp_path / "closed.vtp"
    sphere.save(str(path))
    out = tmp_path / "held"
    assert main(["perfect", str(path), "-o", str(out), "--no-pictures", "--max-iters", "20"]) in (0, 1)
    err = capsys.readouterr().err
    assert (f"closed.vtp: the mesh is closed, with no boundary to hold (perfect's default, CONTRACT.md): perfect "
            f"holds the {int(bottom.sum())} vertices the file marks as supports") in err
    state = np.load(out / "state.npz")
    assert np.array_equal(np.flatnonzero(state["fixed"]), np.flatnonzero(bottom))
    assert main(["perfect", str(path), "--fixed", "0", "-o", str(tmp_path / "one"), "--no-pictures",
                 "--max-iters", "20"]) in (0, 1)
    assert "the file marks" not in capsys.readouterr().err
    del sphere.point_data["fixed"]
    sphere.save(str(path))
    assert main(["perfect", str(path), "-o", str(tmp_path / "none"), "--no-pictures"]) == 2
    assert "no boundary" in capsys.readouterr().err
