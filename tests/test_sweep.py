"""Parameter sweeps (formfind.sweep): spec validation, variants and keys, failing variants, resume, Dask = serial."""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import subprocess
import sys
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from formfind import sweep
from formfind.errors import OptionError, SpecError
from formfind.structures import CATALOGUE_PACKAGE
from formfind.sweep import expand_variants, read_sweep_spec, run_sweep, toml_dumps

# 12 variants: 4 that solve (cross vault on its corners, two thicknesses, two sizes), 4 whose support rule selects
# no vertex and 4 whose rule names a vertex the mesh does not have (SupportError: only the variant's mesh can tell;
# a malformed rule or a negative thickness is refused when the spec is read). Small meshes keep every solve well
# under a second.
SPEC = {
    "name": "test-sweep",
    "metrics": ["residual_max_rel", "n_vertices", "rise"],
    "base": {"structure": "cross-vault"},
    "parameters": {"thickness": [0.05, 0.1], "supports": ["corners", "below:-5", "0,99999"], "size": [60, 80]},
    "method": {"tol": 1e-6, "max_iters": 500},
    "output": {"vtp": False},
}
N_OK = 4
# the same variants without thumbnails (other keys: the thumbnail settings are part of a variant), for the runs
# that test bookkeeping rather than pictures
FAST = {**SPEC, "output": {"vtp": False, "thumbnail": False}}
# columns that legitimately differ between runs: timings, where it ran
VOLATILE = {"time_s", "wall_s", "host", "worker"}


def _rows_equal(a: list[dict], b: list[dict]) -> None:
    assert len(a) == len(b)
    for ra, rb in zip(a, b):
        assert ra.keys() == rb.keys()
        for k in ra:
            if k in VOLATILE:
                continue
            va, vb = ra[k], rb[k]
            if isinstance(va, float) and isinstance(vb, float):
                assert math.isclose(va, vb, rel_tol=1e-9, abs_tol=1e-12), (ra["label"], k, va, vb)
            else:
                assert va == vb, (ra["label"], k, va, vb)


def _strip(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in ("key", "result_dir", "thumbnail")} for r in rows]


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial") / "sweep"
    return run_sweep(SPEC, out, workers=0)


# ------------------------------------------------------------------------------------------------ the spec
@pytest.mark.parametrize("patch, match", [
    ({"bogus": 1}, r"field 'bogus' is not a sweep spec field"),
    ({"base": {}}, r"field 'base' is missing"),
    ({"base": {"structure": "no-such-vault"}}, r"field 'base.structure' = 'no-such-vault' is not in the catalogue"),
    ({"base": {"structure": "cross-vault", "size": 3}}, r"field 'base.size' must be an integer vertex count"),
    ({"parameters": {}}, r"field 'parameters' is empty"),
    ({"parameters": {"thickness": [0.1, "thick"]}}, r"field 'parameters.thickness\[1\]' must be a number"),
    ({"parameters": {"thicknes": [0.1]}}, r"field 'parameters.thicknes' is not a sweep parameter"),
    ({"parameters": {"size": [80.5]}}, r"field 'parameters.size\[0\]' must be an integer"),
    ({"parameters": {"supports": [3]}}, r"field 'parameters.supports\[0\]' must be a support rule string"),
    # malformed support rules and loads every variant would refuse were an error row in each (exit 0) before
    ({"parameters": {"supports": ["corners", "outr"]}}, r"field 'parameters.supports\[1\]' = 'outr': unknown support "
                                                       r"rule 'outr' \(did you mean 'outer'\?\)"),
    ({"parameters": {"supports": "corners+box:1,1,1"}}, r"field 'parameters.supports' = 'corners\+box:1,1,1': "
                                                       r"support rule 'box:1,1,1' needs 6 numbers"),
    ({"parameters": {"thickness": [0.1, -1.0]}}, r"field 'parameters.thickness\[1\]' is refused: thickness must "
                                                 r"be a finite number >= 0"),
    ({"parameters": {"live_load": {"start": -1.0, "stop": 1.0, "num": 3}}}, r"field 'parameters.live_load' is "
                                                                            r"refused: live_load must be"),
    ({"parameters": {"unit_weight": {"min": -1.0, "max": 20.0}}, "sampling": {"mode": "random", "samples": 4}},
     r"field 'parameters.unit_weight.min' is refused: unit_weight must be"),
    ({"parameters": {"rise": [2.0, 0.0]}}, r"field 'parameters.rise\[1\]' is refused: rise must be a positive"),
    ({"parameters": {"generator.rise": [2.0, -1.0]}}, r"field 'parameters.generator.rise' = -1.0 is refused by "
                                                      r"structure cross-vault: its parameters.rise must be a positive"),
    ({"parameters": {"generator.profile": ["gothic"], "generator.rise": [2.0]}},
     r"field 'parameters.generator.profile' = 'gothic' is refused by structure cross-vault with every value of the "
     r"other generator parameters swept: its parameters.profile must be one of"),
    ({"parameters": {"generator.rise": [2.0, 6.0], "generator.span": [10.0, 11.0]}},
     r"'parameters.generator.rise' = 6.0 is refused .* its parameters.rise = 6 exceeds half the span \(5\)"),
    ({"parameters": {"generator.rise": ["high"]}}, r"'parameters.generator.rise' = 'high' is refused by structure "
                                                   r"cross-vault: its parameters.rise must be a number, got str"),
    ({"base": {"generator": "cross-vault", "supports": "corners:200"}}, r"field 'base.supports' = 'corners:200': "
                                                                        r"support rule 'corners:200': the corner"),
    ({"parameters": {"thickness": {"min": 0.05, "max": 0.2}}}, r"field 'parameters.thickness' = \{min, max\} is a "
                                                               r"continuous range"),
    ({"parameters": {"thickness": {"start": 0.05, "stop": 0.2}}}, r"field 'parameters.thickness' range table"),
    ({"parameters": {"thickness": {"start": 0.2, "stop": 0.1, "step": 0.05}}}, r"parameters.thickness.step"),
    ({"parameters": {"generator.spn": [8.0]}}, r"field 'parameters.generator.spn' is not a parameter of generator "
                                               r"'cross-vault'"),
    ({"parameters": {"method.acel": ["none"]}}, r"field 'parameters.method.acel' is not a form_find option"),
    ({"method": {"tol": "small"}}, r"field 'method.tol' must be a number"),
    ({"method": {"max_iter": 10}}, r"field 'method.max_iter' is not a form_find option"),
    # values form_find's options refuse on their own were an error row in every variant (exit 0) before
    ({"method": {"tol": 0.0}}, r"field 'method.tol' is refused: tol must be a positive number, got 0.0"),
    ({"method": {"accel": "fast"}}, r"field 'method.accel' is refused: unknown accel 'fast'"),
    ({"method": {"rise": -1.0}}, r"field 'method.rise' is refused: rise must be a positive number of metres"),
    ({"parameters": {"method.memory": [4, 0]}}, r"field 'parameters.method.memory\[1\]' is refused: memory must be"),
    ({"metrics": ["speed"]}, r"field 'metrics\[0\]' = 'speed' is not a metric"),
    ({"sampling": {"mode": "random"}}, r"field 'sampling.samples' must be an integer"),
    ({"sampling": {"mode": "latin"}}, r"field 'sampling.mode' must be 'grid' or 'random'"),
    # a count by a range's name had no hint ('n' and 'num' are nowhere near 'samples' for difflib)
    ({"sampling": {"mode": "random", "n": 4}}, r"field 'sampling.n' is not a sampling field \(the number of random "
                                               r"variants is 'samples'\); valid: mode, samples, seed"),
    ({"sampling": {"num": 4}}, r"field 'sampling.num' is not a sampling field \(the number of random variants"),
    ({"sampling": {"sed": 4}}, r"field 'sampling.sed' is not a sampling field \(did you mean 'seed'\?\)"),
    # a mesh file under the name 'mesh' (or file, path, input) was told only the list of base fields
    ({"base": {"mesh": "vault.obj"}}, r"field 'base.mesh' is not a base field: a mesh file is the base structure, "
                                     r"structure = \"vault.obj\" \(a path relative to the spec\)"),
    ({"output": {"thumbnail_view": "side"}}, r"field 'output.thumbnail_view'"),
    ({"plot": {"metrics": ["label"]}}, r"field 'plot.metrics' must be a non-empty list of numeric columns"),
])
def test_spec_errors_name_the_field(patch, match):
    spec = {**SPEC, **patch}
    with pytest.raises(SpecError, match=match):
        read_sweep_spec(spec)


def test_generator_values_refused_with_some_others_only_are_rows():
    """A circular cross vault's rise of 6 m exceeds half of a 10 m span but not of a 20 m one: swept together,
    the spec is read, and only that variant is an error row."""
    spec = read_sweep_spec({**SPEC, "parameters": {"generator.rise": [2.0, 6.0], "generator.span": [10.0, 20.0]}})
    assert len(expand_variants(spec)) == 4


def test_spec_files_toml_json_and_relative_paths(tmp_path):
    (tmp_path / "specs").mkdir()
    (tmp_path / "specs" / "ends.txt").write_text("# the two corners on y = -5\n0\n8\n")
    struct = tomllib.loads((resources.files(CATALOGUE_PACKAGE) / "cross-vault.toml").read_text())
    struct["name"] = "my-vault"
    (tmp_path / "specs" / "my-vault.toml").write_text(toml_dumps(struct))
    text = ('name = "t"\n[base]\nstructure = "specs/my-vault.toml"\nsize = 81\n'
            '[parameters]\nsupports = ["corners", "file:specs/ends.txt+corners"]\n')
    (tmp_path / "s.toml").write_text(text)
    spec = read_sweep_spec(tmp_path / "s.toml")
    # the file rule is read on the client: workers get the indices, not a path they may not see
    assert spec.parameters[0].values == ("corners", "0,8+corners")
    assert spec.structures["specs/my-vault.toml"]["spec"]["name"] == "my-vault"
    (tmp_path / "s.json").write_text(json.dumps(tomllib.loads(text)))
    assert [v.key for v in expand_variants(read_sweep_spec(tmp_path / "s.json"))] == \
        [v.key for v in expand_variants(spec)]
    (tmp_path / "bad.toml").write_text("name = \n")
    with pytest.raises(SpecError, match="not valid TOML"):
        read_sweep_spec(tmp_path / "bad.toml")
    (tmp_path / "s2.toml").write_text(text.replace("ends.txt", "missing.txt"))
    with pytest.raises(SpecError, match=r"field 'parameters.supports\[1\]'.*cannot read"):
        read_sweep_spec(tmp_path / "s2.toml")


def test_toml_dumps_round_trips_every_catalogue_spec():
    for entry in resources.files(CATALOGUE_PACKAGE).iterdir():
        if entry.name.endswith(".toml"):
            data = tomllib.loads(entry.read_text())
            assert tomllib.loads(toml_dumps(data)) == data, entry.name
    odd = {"a b": "quote \" and \\ and \n", "x": [1.5e-300, -0.0, 3], "t": {"inner": {"k": True}}}
    assert tomllib.loads(toml_dumps(odd)) == odd


def test_grid_order_ranges_dedupe_and_keys(monkeypatch):
    spec = read_sweep_spec({"base": {"structure": "pavilion-vault", "size": 80},
                            "parameters": {"thickness": {"start": 0.1, "stop": 0.3, "step": 0.1},
                                           "supports": ["outer", "outer", "corners"],
                                           "generator.rise": {"start": 2.0, "stop": 3.0, "num": 2}}})
    vs = expand_variants(spec)
    assert len(vs) == 3 * 2 * 2  # the duplicate 'outer' is one value
    assert [v.params["thickness"] for v in vs[::4]] == [0.1, 0.2, 0.3]  # first parameter slowest, no 0.30000000000000004
    assert vs[0].params == {"thickness": 0.1, "supports": "outer", "generator.rise": 2.0}
    assert vs[1].params["generator.rise"] == 3.0
    assert len({v.key for v in vs}) == len(vs)
    assert [v.key for v in expand_variants(spec)] == [v.key for v in vs]  # stable
    # the key covers the formfind version: an upgrade recomputes
    monkeypatch.setattr(sweep, "__version__", "999.0")
    assert {v.key for v in expand_variants(spec)}.isdisjoint({v.key for v in vs})


def test_random_sampling_is_seeded():
    raw = {"base": {"structure": "pavilion-vault", "size": 80}, "sampling": {"mode": "random", "samples": 6, "seed": 3},
           "parameters": {"thickness": {"min": 0.02, "max": 0.3, "log": True}, "live_load": {"min": 0.0, "max": 2.0},
                          "supports": ["outer", "boundary-all"], "size": {"min": 60, "max": 120}}}
    a = expand_variants(read_sweep_spec(raw))
    b = expand_variants(read_sweep_spec(raw))
    assert [v.key for v in a] == [v.key for v in b] and len(a) == 6
    t = np.array([v.params["thickness"] for v in a])
    assert np.all((t >= 0.02) & (t <= 0.3)) and len(set(t)) == 6
    assert all(isinstance(v.params["size"], int) and 60 <= v.params["size"] <= 120 for v in a)
    raw["sampling"]["seed"] = 4
    assert [v.key for v in expand_variants(read_sweep_spec(raw))] != [v.key for v in a]


@pytest.mark.parametrize("change,needle", [
    (lambda d: d["parameters"].__setitem__("thicknes", [0.1]),
     "field 'parameters.thicknes' is not a sweep parameter (did you mean 'thickness'?); valid: structure"),
    (lambda d: d["method"].__setitem__("max_iter", 10),
     "field 'method.max_iter' is not a form_find option (did you mean 'max_iters'?); valid:"),
    (lambda d: d["parameters"].__setitem__("method.tols", [1e-6]),
     "field 'parameters.method.tols' is not a form_find option (did you mean 'method.tol'?)"),
    (lambda d: d["base"].__setitem__("sturcture", "arch"), "field 'base.sturcture' is not a base field (did you "
                                                           "mean 'structure'?)"),
    (lambda d: d["base"].__setitem__("thickness", 0.2),
     "field 'base.thickness' is a load: write it under [base.loads] (thickness = ...), or sweep it under [parameters]"),
    (lambda d: d.__setitem__("metric", ["rise"]), "field 'metric' is not a sweep spec field (did you mean "
                                                  "'metrics'?)"),
    (lambda d: d["output"].__setitem__("vtk", False), "field 'output.vtk' is not an output field (did you mean "
                                                      "'vtp'?)"),
    (lambda d: d.__setitem__("parameters", {"generator.rsie": [1.0, 2.0]}), "field 'parameters.generator.rsie' is "
     "not a parameter of generator 'cross-vault' (structure cross-vault) (did you mean 'rise'?)"),
    (lambda d: d["base"].__setitem__("structure", "cross-vaul"),
     "field 'base.structure' = 'cross-vaul' is not in the catalogue (did you mean 'cross-vault'?) (arch,"),
])
def test_a_mistyped_name_gets_the_nearest_valid_one(change, needle):
    """A typo in a field, parameter or option name is named with the valid names, and the nearest of them."""
    import copy
    spec = copy.deepcopy(SPEC)
    change(spec)
    with pytest.raises(SpecError) as info:
        expand_variants(read_sweep_spec(spec))
    assert needle in str(info.value), str(info.value)


def test_option_errors_before_anything_is_written(tmp_path):
    with pytest.raises(OptionError, match="workers must be an integer >= 0"):
        run_sweep(SPEC, tmp_path / "o", workers=-1)
    with pytest.raises(OptionError, match="not several|give one of them"):
        run_sweep(SPEC, tmp_path / "o", workers=2, scheduler="tcp://127.0.0.1:1")
    with pytest.raises(SpecError):
        run_sweep({**SPEC, "parameters": {}}, tmp_path / "o", workers=0)
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------------------------------------ running
def test_failing_variants_are_rows_and_leave_the_others_intact(serial):
    res = serial
    out = res.outdir
    assert res.n_variants == 12 and res.n_run == 12 and res.n_skipped == 0 and not res.interrupted
    assert res.n_failed == 12 - N_OK
    for r in res.rows:
        if r["supports"] == "below:-5":
            assert r["status"] == "error" and r["error"].startswith("SupportError: support rule 'below:-5' selects "
                                                                    "no vertex")
        elif r["supports"] == "0,99999":
            assert r["status"] == "error" and r["error"].startswith("SupportError: support rule '0,99999': vertex "
                                                                    "index 99999 is out of range")
        else:
            assert r["converged"] and r["status"] == "converged" and r["error"] == ""
            assert r["residual_max_rel"] < 1e-9
            # total thrust = sum of the horizontal reaction magnitudes, from the saved reactions
            rx = np.genfromtxt(out / r["result_dir"] / "reactions.csv", delimiter=",", names=True)
            assert r["total_thrust"] == pytest.approx(np.hypot(rx["rx"], rx["ry"]).sum(), rel=1e-12)
            assert r["reaction_sum_z"] == pytest.approx(r["total_load"], rel=1e-9)
            assert abs(r["reaction_sum_x"]) < 1e-8 * r["total_load"]
            saved = json.loads((out / r["result_dir"] / "result.json").read_text())
            assert saved["sweep"]["key"] == r["key"] and saved["n_vertices"] == r["n_vertices"]
            assert not Path(r["result_dir"]).is_absolute() and (out / r["thumbnail"]).stat().st_size > 1000
        if r["status"] == "error":
            assert r["result_dir"] == "" and r["iterations"] is None
    # the thickness reached the loads: twice the self-weight, the same 5 kN crown load of the catalogue spec
    by = {(r["thickness"], r["size"]): r for r in res.rows if r["status"] == "converged"}
    for size in (60, 80):
        thin, thick = by[(0.05, size)], by[(0.1, size)]
        assert thick["total_load"] - 5.0 == pytest.approx(2 * (thin["total_load"] - 5.0), rel=1e-12)
        assert thick["total_thrust"] > thin["total_thrust"]


def test_a_mesh_file_is_swept_as_it_is(tmp_path):
    """A designer's own mesh as the sweep's structure ('is not in the catalogue' before): read once on the client,
    carried to the workers in the payload (outer supports, or a .sss file's), swept over loads and supports; each
    variant is the network `formfind solve FILE --thickness T` finds. A size or a generator parameter is refused
    (the mesh is used as it is), and so is a missing file, naming the field."""
    from formfind.io import write_obj
    from formfind.loads import LoadCase
    from formfind.structures import load_structure
    from formfind.thrust import ThrustNetwork, form_find
    path = tmp_path / "designs" / "shell.obj"
    path.parent.mkdir()
    write_obj(path, load_structure("pavilion-vault", size=60).mesh)
    spec = {"base": {"structure": "designs/shell.obj"}, "parameters": {"thickness": [0.1, 0.2],
            "supports": ["outer", "corners+near:5,5,0:1"]}, "output": {"vtp": False, "thumbnail": False}}
    (tmp_path / "sweep.toml").write_text(toml_dumps(spec))
    res = run_sweep(tmp_path / "sweep.toml", tmp_path / "out", workers=0, plots=False)   # relative to the spec
    assert [r["status"] for r in res.rows if r["supports"] == "outer"] == ["converged", "converged"]
    thin, thick = (next(r for r in res.rows if r["supports"] == "outer" and r["thickness"] == t) for t in (0.1, 0.2))
    assert thick["total_load"] == pytest.approx(2 * thin["total_load"], rel=1e-12)
    direct = form_find(ThrustNetwork.from_file(path, loads=LoadCase(thickness=0.2)))
    reactions = direct.reactions
    assert thick["total_thrust"] == pytest.approx(np.hypot(reactions[:, 0], reactions[:, 1]).sum(), rel=1e-12)
    assert thick["deviation_max"] == pytest.approx(direct.summary()["deviation_max"], rel=1e-12)
    # a .sss file: its own pins and its stored loads (null in the payload where it stores 0: computed)
    mesh = load_structure("pavilion-vault", size=60).mesh
    pinned = mesh.boundary_vertex_mask
    stored = np.where(np.arange(mesh.n_vertices) % 2 == 0, 0.0, 1.5)
    from formfind.testing import sss_text
    (tmp_path / "designs" / "net.sss").write_text(sss_text(mesh, stored, pinned))
    sss = run_sweep({"base": {"structure": str(tmp_path / "designs" / "net.sss")},
                     "parameters": {"thickness": [0.1]}, "output": {"vtp": False, "thumbnail": False}},
                    tmp_path / "sss", workers=0, plots=False)
    direct = form_find(ThrustNetwork.from_file(tmp_path / "designs" / "net.sss"))
    assert sss.rows[0]["status"] == "converged" and direct.summary()["n_supports"] == int(pinned.sum())
    assert sss.rows[0]["total_load"] == pytest.approx(float(direct.loads.sum()), rel=1e-12)
    assert sss.rows[0]["total_thrust"] == pytest.approx(direct.summary()["total_thrust"], rel=1e-12)
    for patch, field in (({"base": {"structure": "designs/shell.obj", "size": 80}}, "base.size"),
                         ({"parameters": {"generator.rise": [1.0, 2.0]}}, "parameters.generator.rise"),
                         ({"base": {"structure": "designs/none.obj"}}, "base.structure")):
        with pytest.raises(SpecError, match=field.replace(".", r"\.")):
            read_sweep_spec({**spec, **patch}, base_dir=tmp_path)


def test_the_warnings_of_reading_a_mesh_file_reach_every_variant(tmp_path):
    """The file is read on the client; its reading warnings (here: drawn in mm, read in m, so 1000 times too large)
    were only on the client's stderr, and each variant's result.json said warnings []."""
    from formfind.errors import FormfindWarning
    from formfind.io import write_obj
    from formfind.structures import load_structure
    mesh = load_structure("pavilion-vault", size=60).mesh
    write_obj(tmp_path / "shell_mm.obj", mesh.with_vertices(mesh.vertices * 1000))
    with pytest.warns(FormfindWarning, match="give --units mm"):
        res = run_sweep({"base": {"structure": str(tmp_path / "shell_mm.obj")}, "parameters": {"thickness": [0.1]},
                         "output": {"vtp": False, "thumbnail": False}}, tmp_path / "out", workers=0, plots=False)
    saved = json.loads((tmp_path / "out" / res.rows[0]["result_dir"] / "result.json").read_text())
    assert [w.endswith("read in mm it spans 10 m: give --units mm") for w in saved["warnings"]] == [True]


def test_base_units_and_up_read_the_mesh_files_swept(tmp_path):
    """base.units and base.up say how the mesh files of a sweep are read, as solve's --units and --up: a vault
    drawn in mm and y up sweeps as the one drawn in m, z up (base.units was ignored where parameters.structure
    named the file, and refused next to base.structure). Without a mesh file, or with an inline generator (up),
    or with a value of the wrong kind, the field is named."""
    from formfind.formats import write_any
    from formfind.structures import load_structure
    mesh = load_structure("pavilion-vault", size=60).mesh
    v = mesh.vertices
    write_any(tmp_path / "vault.obj", mesh)
    write_any(tmp_path / "vault_mm_y_up.obj", mesh, 1000 * np.column_stack([v[:, 0], v[:, 2], -v[:, 1]]))
    out = {"vtp": False, "thumbnail": False}
    ref = run_sweep({"base": {"structure": str(tmp_path / "vault.obj")}, "parameters": {"thickness": [0.1]},
                     "output": out}, tmp_path / "ref", workers=0, plots=False).rows[0]
    drawn = str(tmp_path / "vault_mm_y_up.obj")
    for k, base in enumerate(({"structure": drawn, "units": "mm", "up": "y"}, {"units": "mm", "up": "y"})):
        params = {"thickness": [0.1]} if "structure" in base else {"structure": [drawn], "thickness": [0.1]}
        row = run_sweep({"base": base, "parameters": params, "output": out}, tmp_path / f"s{k}", workers=0,
                        plots=False).rows[0]
        assert row["status"] == "converged"
        for key in ("total_load", "total_thrust", "deviation_max", "max_force"):
            assert row[key] == pytest.approx(ref[key], rel=1e-9), key
    for base, params, field, match in (
            ({"units": "mm"}, {"structure": ["pavilion-vault"]}, "base.units", "no structure swept is a mesh file"),
            ({"structure": "vault.obj", "up": "x"}, {}, "base.up", "must be one of z, y"),
            ({"structure": "vault.obj", "units": 1000}, {}, "base.units", "must be one of mm, cm, m"),
            ({"generator": "grid_vault", "up": "y"}, {}, "base.up", "generated z up")):
        with pytest.raises(SpecError, match=rf"field '{field}' .*{match}"):
            read_sweep_spec({"base": base, "parameters": {"thickness": [0.1], **params}}, base_dir=tmp_path)


def test_a_mesh_file_swept_with_generated_structures(tmp_path):
    """A sweep over a designer's mesh file and a catalogue structure at several sizes and rises was refused
    ("base.size sets the vertex count of generated structures"): the size and generator parameters now apply to
    the generated structure only, the mesh file runs once (those columns empty in its row, as formfind compare
    runs a file once whatever --sizes), and its result is the file's own. Without a generated structure they are
    refused as before."""
    from formfind.io import write_obj
    from formfind.loads import LoadCase
    from formfind.structures import load_structure
    from formfind.thrust import ThrustNetwork, form_find
    path = tmp_path / "shell.obj"
    write_obj(path, load_structure("pavilion-vault", size=64).mesh)
    spec = {"parameters": {"structure": [str(path), "pavilion-vault"], "size": [49, 100],
                           "generator.rise": [2.0, 3.0], "thickness": [0.1]},
            "output": {"vtp": False, "thumbnail": False}}
    res = run_sweep(spec, tmp_path / "out", workers=0)
    rows = [(r["structure"] == str(path), r["size"], r["generator.rise"], r["status"]) for r in res.rows]
    assert rows == [(True, None, None, "converged")] + [(False, n, h, "converged") for n in (49, 100)
                                                        for h in (2.0, 3.0)], rows
    direct = form_find(ThrustNetwork.from_file(path, loads=LoadCase(thickness=0.1)))
    assert res.rows[0]["deviation_max"] == pytest.approx(direct.summary()["deviation_max"], rel=1e-12)
    small, large = (json.loads((tmp_path / "out" / res.rows[k]["result_dir"] / "result.json").read_text())
                    for k in (1, 3))
    assert (small["n_vertices"], large["n_vertices"]) == (49, 100)
    assert res.rows[0]["label"] == f"structure={path} thickness=0.1"
    assert (tmp_path / "out" / "summary.png").is_file()
    with pytest.raises(SpecError, match=r"parameters\.size"):
        read_sweep_spec({"parameters": {"structure": [str(path)], "size": [49, 100]}})


def test_yes_no_options_take_true_or_false_only(tmp_path):
    """``run_sweep(..., plots="no")`` drew the plots (a truthy string), and ``retry_failed=1`` passed as a flag;
    refused before anything is written."""
    for kwargs in ({"plots": "no"}, {"retry_failed": 1}):
        with pytest.raises(OptionError, match=rf"{next(iter(kwargs))} must be True or False, got "):
            run_sweep(SPEC, tmp_path / "s", workers=0, **kwargs)
        assert not (tmp_path / "s").exists()


def test_a_spec_dict_from_a_script_takes_numpy_values():
    """From Python, `"thickness": np.linspace(0.05, 0.2, 4)` was refused ("must be a number, got ndarray"), and so
    was a numpy float32: a spec dict's numpy arrays and scalars are read as the lists and numbers the same spec
    holds in TOML."""
    spec = {"base": {"structure": "pavilion-vault", "size": np.int64(25)},
            "parameters": {"thickness": np.linspace(0.05, 0.2, 4), "rise": [np.float32(2.0)]},
            "method": {"tol": np.float64(1e-6), "max_iters": np.int32(400)}}
    read = read_sweep_spec(spec)
    assert [v.payload["loads"]["thickness"] for v in expand_variants(read)] == [0.05, 0.1, 0.15000000000000002, 0.2]
    as_toml = read_sweep_spec(tomllib.loads(toml_dumps({"base": {"structure": "pavilion-vault", "size": 25},
                                                         "parameters": {"thickness": [0.05, 0.1, 0.15000000000000002,
                                                                                      0.2], "rise": [2.0]},
                                                         "method": {"tol": 1e-6, "max_iters": 400}})))
    assert [v.key for v in expand_variants(read)] == [v.key for v in expand_variants(as_toml)]
    with pytest.raises(SpecError, match=r"parameters\.thickness\[0\]. must be a number, got str"):
        read_sweep_spec({**spec, "parameters": {"thickness": np.array(["0.1", "x"])}})


def test_summary_plot_joins_numeric_values_only(tmp_path, monkeypatch):
    """Variants along a categorical parameter (two structures) were joined by a line as if ordered."""
    from matplotlib.figure import Figure
    figures = []
    savefig = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda self, *a, **k: (figures.append(self), savefig(self, *a, **k))[1])
    rows = [{"structure": s, "thickness": t, "total_thrust": v, "converged": True}
            for s, t, v in (("a.obj", 0.1, 1.0), ("pavilion-vault", 0.1, 2.0), ("a.obj", 0.2, 2.0),
                            ("pavilion-vault", 0.2, 4.0))]
    sweep.plot_sweep(tmp_path / "s.png", rows, ["structure", "thickness"], ["total_thrust"])
    by_structure, by_thickness = figures[0].axes[:2]
    joined = lambda ax: [ln for ln in ax.get_lines() if ln.get_linestyle() not in ("None", "none", "") and
                         len(ln.get_xdata()) > 1]
    assert not joined(by_structure) and len(joined(by_thickness)) == 2


def test_summary_plot_of_a_sweep_whose_variants_all_failed(tmp_path):
    """Where every variant failed (a support rule that selects no vertex of the mesh), the legend had nothing to
    show and raised: summary.png was "not drawn". Its panels are drawn empty now, without a warning."""
    import warnings
    rows = [{"supports": rule, "thickness": t, "total_thrust": None, "converged": False}
            for rule in ("below:-5", "below:-6") for t in (0.1, 0.2)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        path = sweep.plot_sweep(tmp_path / "s.png", rows, ["supports", "thickness"], ["total_thrust"])
    assert path.stat().st_size > 1000


def test_table_files(serial):
    out = serial.outdir
    with open(out / "sweep.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["key"] for r in rows] == [r["key"] for r in serial.rows]
    assert list(rows[0]) == serial.columns
    ok = next(r for r, s in zip(rows, serial.rows) if s["converged"])
    ref = next(s for s in serial.rows if s["converged"])
    assert float(ok["total_thrust"]) == ref["total_thrust"]  # 17 significant digits
    pq = pytest.importorskip("pyarrow.parquet")
    table = pq.read_table(out / "sweep.parquet")
    assert table.column_names == serial.columns and table.num_rows == 12
    assert table.schema.field("total_thrust").type == "double"
    for name in ("summary.png", "contact_sheet.png", "sweep.json"):
        assert (out / name).stat().st_size > 0
    assert len(json.loads((out / "sweep.json").read_text())["variants"]) == 12


def test_interrupted_sweep_resumes_without_redoing_work(tmp_path):
    out = tmp_path / "sweep"
    seen = []

    def interrupt_after_three(row, n_done, n_total):
        seen.append(row["key"])
        if n_done == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(FAST, out, workers=0, callback=interrupt_after_three, plots=False)
    with open(out / "sweep.csv", newline="") as fh:
        assert [r["key"] for r in csv.DictReader(fh)] == seen  # the table of what was done is written
    stamps = {k: json.loads((out / "records" / f"{k}.json").read_text())["computed_at"] for k in seen}
    mtimes = {k: os.stat(out / "records" / f"{k}.json").st_mtime_ns for k in seen}
    res = run_sweep(FAST, out, workers=0, plots=False)
    assert res.n_skipped == 3 and res.n_run == 9 and len(res.rows) == 12
    for k in seen:
        rec = json.loads((out / "records" / f"{k}.json").read_text())
        assert rec["computed_at"] == stamps[k] and os.stat(out / "records" / f"{k}.json").st_mtime_ns == mtimes[k]
    # a third run has nothing to do (and starts no cluster: workers=None with nothing pending)
    again = run_sweep(FAST, out, plots=False)
    assert again.n_run == 0 and again.n_skipped == 12
    _rows_equal(again.rows, res.rows)
    # errors from bad input are final unless asked; a deleted result folder is redone
    import shutil
    ok = next(r for r in res.rows if r["converged"])
    shutil.rmtree(out / ok["result_dir"])
    retry = run_sweep(FAST, out, workers=0, retry_failed=True, plots=False)
    assert retry.n_run == 12 - N_OK + 1


def test_local_cluster_gives_the_same_rows_as_serial(serial, tmp_path):
    pytest.importorskip("distributed")
    from dask.distributed import Client, LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        res = run_sweep(SPEC, tmp_path / "dask", client=client)
        assert client.status == "running"  # a client given is left open
        # an existing cluster by its scheduler address; half the variants are done, so this resumes
        out2 = tmp_path / "dask2"
        run_sweep({**FAST, "parameters": {**FAST["parameters"], "size": [60]}}, out2, workers=0, plots=False)
        res2 = run_sweep(FAST, out2, scheduler=cluster.scheduler_address, plots=False)
        # that address is the open client's scheduler: the sweep used that client (one per scheduler in a process)
        # rather than a second one, and left it open
        from formfind.sweep import _open_client_of
        assert _open_client_of(cluster.scheduler_address) is client and client.status == "running"
        assert _open_client_of(cluster.scheduler_address.replace("tcp://", "")) is client
        assert _open_client_of("tcp://127.0.0.1:1") is None
    assert res.n_run == 12 and res.n_failed == 12 - N_OK
    _rows_equal(res.rows, serial.rows)
    assert res2.n_skipped == 6 and res2.n_run == 6
    # the thumbnail-free variants have their own keys and paths; everything else is the same
    _rows_equal(_strip(res2.rows), _strip(serial.rows))
    assert all(r["thumbnail"] == "" for r in res2.rows)
    workers = {r["worker"] for r in res.rows}
    assert all(w.startswith("tcp://") for w in workers)  # ran on the workers, not here
    pids = {json.loads((res.outdir / "records" / f"{r['key']}.json").read_text())["pid"] for r in res.rows}
    assert os.getpid() not in pids
    # the files were written by the client from the returned data
    for r in res.rows:
        if r["converged"]:
            a = np.load(res.outdir / r["result_dir"] / "state.npz")
            b = np.load(serial.outdir / r["result_dir"] / "state.npz")
            np.testing.assert_allclose(a["vertices"], b["vertices"], rtol=1e-9, atol=1e-12)


# ------------------------------------------------------------------------------------------------ command line
def test_main_and_module_entry(tmp_path, capsys):
    spec_path = tmp_path / "s.toml"
    spec_path.write_text('[base]\nstructure = "cross-vault"\nsize = 60\n[parameters]\nthickness = [0.1]\n'
                         '[output]\nvtp = false\nthumbnail = false\n[plot]\ncontact_sheet_max = 0\n')
    parser = sweep.add_arguments(argparse.ArgumentParser())
    args = parser.parse_args([str(spec_path), "-o", str(tmp_path / "o"), "--workers", "0", "--no-plots"])
    assert sweep.main(args) == 0
    # one variant is "1 variant" (it said "1 variants"), on the last line and in the result's repr
    last = capsys.readouterr().err
    assert f"sweep {tmp_path / 'o'}: 1 variant, 1 run, 0 already done, 1 converged, 0 failed (" in last
    assert repr(run_sweep(spec_path, tmp_path / "o", workers=0, plots=False)).startswith(
        f"<SweepResult {tmp_path / 'o'}: 1 variant, 0 run, 1 already done, ")
    assert (tmp_path / "o" / "sweep.csv").is_file() and not (tmp_path / "o" / "summary.png").exists()
    bad = tmp_path / "bad.toml"
    bad.write_text('[base]\nstructure = "cross-vault"\n[parameters]\nthickness = ["x"]\n')
    proc = subprocess.run([sys.executable, "-m", "formfind.sweep", str(bad), "-o", str(tmp_path / "b")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "parameters.thickness[0]' must be a number" in proc.stderr
    assert not (tmp_path / "b").exists()


def test_a_structure_spec_or_a_result_record_is_named_as_such(tmp_path):
    """``formfind sweep structures/arch.toml`` said "field 'source' is not a sweep spec field", and a result.json
    "field 'schema_version' ..."; each now says what the file is and what a sweep spec holds."""
    from formfind.structures import _catalogue_entries
    arch = tmp_path / "arch.toml"
    arch.write_text(_catalogue_entries()["arch"].read_text(encoding="utf-8"))
    with pytest.raises(SpecError, match=r"arch\.toml is a structure spec \(it has 'generator'\), not a sweep spec: "
                                        r"solve it with formfind solve .*arch\.toml, or sweep it from a sweep spec "
                                        r"whose \[base\] has structure = "):
        read_sweep_spec(arch)
    record = tmp_path / "result.json"
    record.write_text('{"schema_version": 3, "kind": "thrust", "status": "converged"}')
    with pytest.raises(SpecError, match=r"result\.json is a formfind result record, not a sweep spec"):
        read_sweep_spec(record)
