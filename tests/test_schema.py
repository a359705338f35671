"""Tests of formfind.schema: catalogue specs and real result.json files validate; mutations fail naming the field;
the schemas are valid JSON Schema (checked with jsonschema when installed) and agree with it; the CLI."""
from __future__ import annotations

import copy
import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from formfind import schema as S
from formfind.errors import SpecError
from formfind.structures import _catalogue_entries, read_spec


@pytest.fixture(scope="module")
def thrust_result(tmp_path_factory):
    from formfind.output import write_result_folder
    from formfind.structures import load_structure
    from formfind.thrust import ThrustNetwork, form_find

    res = form_find(ThrustNetwork.from_structure(load_structure("cross-vault", size=100)), tol=1e-6)
    out = tmp_path_factory.mktemp("r") / "thrust"
    write_result_folder(res, out, pictures=False, command="formfind solve cross-vault --size 100")
    return out


@pytest.fixture(scope="module")
def perfect_result(tmp_path_factory):
    from formfind import testing as T
    from formfind.output import write_result_folder
    from formfind.perfect import perfect_laplacian

    r = perfect_laplacian(T.make_class_mesh("polygon_convex", np.random.default_rng(0)))
    out = tmp_path_factory.mktemp("r") / "perfect"
    write_result_folder(r, out, pictures=False, command="formfind perfect")
    return out


@pytest.mark.parametrize("name", sorted(_catalogue_entries()))
def test_every_catalogue_spec_validates(name):
    entry = _catalogue_entries()[name]
    assert S.validate_spec(read_spec(entry)) is not None        # with defaults filled in
    S.validate_spec(tomllib.loads(entry.read_text(encoding="utf-8")))  # as written


def test_result_json_validates(thrust_result, perfect_result):
    for folder in (thrust_result, perfect_result):
        doc = S.read_result_json(folder)
        assert doc["schema_version"] == S.SCHEMA_VERSION


def spec():
    return read_spec(_catalogue_entries()["cross-vault"])


@pytest.mark.parametrize("mutate,path,needle", [
    (lambda d: d["loads"].__setitem__("thickness", "x"), "loads.thickness",
     'loads.thickness: expected a number >= 0 (m), got "x"'),
    (lambda d: d["loads"].__setitem__("unit_weight", -20), "loads.unit_weight", "got -20"),
    (lambda d: d.__setitem__("size", 5), "size", "expected an integer >= 10, got 5"),
    (lambda d: d.__setitem__("size", True), "size", "got true"),
    (lambda d: d.__setitem__("generator", "cathedral"), "generator", 'got "cathedral"'),
    (lambda d: d.__setitem__("units", "inch"), "units", 'one of "m", "cm", "mm"'),
    (lambda d: d["parameters"].__setitem__("profile", "gothic"), "parameters.profile", '"parabolic", "circular"'),
    (lambda d: d["parameters"].__setitem__("spn", 3.0), "parameters.spn",
     "is not a known field (did you mean 'span'?); valid fields"),
    (lambda d: d["parameters"].__setitem__("rise", "high"), "parameters.rise", "expected a number"),
    (lambda d: d.pop("supports"), "supports", "is missing"),
    (lambda d: d.__setitem__("supports", []), "supports", "non-empty list of integers"),
    (lambda d: d.__setitem__("colour", "red"), "colour", "is not a known field"),
    (lambda d: d["loads"]["point_loads"][0].__setitem__("fz", -5), "loads.point_loads[0].fz", "got -5"),
    (lambda d: d["loads"]["point_loads"][0].__setitem__("near", [0, 0]), "loads.point_loads[0].near",
     "a list of 3 numbers"),
    (lambda d: d.__setitem__("plan_noise", {"amplitude": 0.5, "seed": 1}), "plan_noise.amplitude", "< 0.4"),
    (lambda d: d.__setitem__("tags", ["a", 2]), "tags[1]", "expected a string"),
])
def test_mutated_spec_names_the_field(mutate, path, needle):
    d = spec()
    mutate(d)
    with pytest.raises(SpecError) as info:
        S.validate_spec(d)
    assert info.value.path == path
    assert needle in str(info.value)


@pytest.mark.parametrize("mutate,path,needle", [
    (lambda d: d.__setitem__("status", "ok"), "status", 'got "ok"'),
    (lambda d: d.__setitem__("iterations", -1), "iterations", "expected an integer >= 0"),
    (lambda d: d.__setitem__("converged", "yes"), "converged", "true or false"),
    (lambda d: d.pop("total_load"), "total_load", "is missing (expected a number > 0 (kN))"),
    (lambda d: d.__setitem__("reaction_sum", [0.0, 1.0]), "reaction_sum", "a list of 3 numbers"),
    (lambda d: d.__setitem__("input_sha256", "abc"), "input_sha256", "matching"),
    (lambda d: d.__setitem__("residual_max_rel", float("nan")), "residual_max_rel", "got NaN"),
    (lambda d: d.__setitem__("kind", "arch"), "kind", '"perfect", "thrust"'),
    (lambda d: d["versions"].__setitem__("numpy", 2), "versions.numpy", "a string or null"),
    (lambda d: d.__setitem__("warnings", "none"), "warnings", "a list of strings"),
])
def test_mutated_result_names_the_field(thrust_result, mutate, path, needle):
    d = json.loads((thrust_result / "result.json").read_text())
    mutate(d)
    with pytest.raises(S.SchemaValidationError) as info:
        S.validate_result(d)
    assert info.value.path == path
    assert needle in str(info.value)


def test_perfect_result_needs_its_fields(perfect_result):
    d = json.loads((perfect_result / "result.json").read_text())
    d.pop("perfect_laplacian_exists")
    with pytest.raises(S.SchemaValidationError, match="perfect_laplacian_exists: is missing"):
        S.validate_result(d)
    d = json.loads((perfect_result / "result.json").read_text())
    d.pop("total_load", None)
    S.validate_result(d)  # thrust fields are not required of a perfect Laplacian


def test_other_schema_version_is_refused(thrust_result):
    d = json.loads((thrust_result / "result.json").read_text())
    d["schema_version"] = S.SCHEMA_VERSION + 1
    with pytest.raises(S.SchemaValidationError, match="schema_version: is .* reads version"):
        S.validate_result(d)


def test_all_errors_are_listed():
    d = spec()
    d["size"] = 1
    d["loads"]["thickness"] = None
    with pytest.raises(S.SchemaValidationError) as info:
        S.validate_spec(d)
    assert len(info.value.errors) == 2 and "(and 1 more)" in str(info.value)


def test_schemas_are_valid_json_schema_and_agree_with_jsonschema(thrust_result):
    jsonschema = pytest.importorskip("jsonschema")
    good = json.loads((thrust_result / "result.json").read_text())
    for schema, docs in ((S.spec_schema(), [read_spec(e) for e in _catalogue_entries().values()]),
                         (S.result_schema(), [good])):
        jsonschema.Draft202012Validator.check_schema(schema)
        v = jsonschema.Draft202012Validator(schema)
        for doc in docs:
            assert not list(v.iter_errors(doc))
            assert not S.schema_errors(doc, schema)
    bad = copy.deepcopy(good)
    bad["n_edges"] = 1.5
    assert list(jsonschema.Draft202012Validator(S.result_schema()).iter_errors(bad))
    assert S.schema_errors(bad, S.result_schema())[0][0] == "n_edges"


def test_schemas_are_copies():
    a = S.spec_schema()
    a["properties"].clear()
    assert S.spec_schema()["properties"]


def test_cli_writes_and_validates(tmp_path, thrust_result):
    out = tmp_path / "schema"
    proc = subprocess.run([sys.executable, "-m", "formfind.schema", "--write", str(out)], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    spec_s = json.loads((out / "spec.schema.json").read_text())
    res_s = json.loads((out / "result.schema.json").read_text())
    assert spec_s == S.spec_schema() and res_s == S.result_schema()
    assert spec_s["x-schema-version"] == S.SCHEMA_VERSION
    entry = _catalogue_entries()["arch"]
    good_spec = tmp_path / "arch.toml"
    good_spec.write_text(entry.read_text(encoding="utf-8"))
    proc = subprocess.run([sys.executable, "-m", "formfind.schema", "--json", str(good_spec), str(thrust_result)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    rep = json.loads(proc.stdout)
    assert [f["valid"] for f in rep["files"]] == [True, True]
    bad = tmp_path / "bad.toml"
    bad.write_text(entry.read_text(encoding="utf-8").replace("size = ", "size = -"))
    proc = subprocess.run([sys.executable, "-m", "formfind.schema", str(bad)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2
    assert "size: expected an integer >= 10" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    proc = subprocess.run([sys.executable, "-m", "formfind.schema"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2


def test_schema_command_checks_a_sweep_spec(tmp_path, capsys):
    """A sweep spec given to ``formfind schema`` was validated as a structure spec ("name: is missing (and 4
    more)"); it is read by the sweep's own reader now: valid, or the field named."""
    from formfind.cli import main
    good = tmp_path / "sweep.toml"
    good.write_text('description = "t"\n[base]\nstructure = "pavilion-vault"\nsize = 80\n'
                    '[parameters]\nthickness = [0.05, 0.1]\n')
    assert main(["schema", str(good)]) == 0
    assert "valid sweep spec" in capsys.readouterr().out
    bad = tmp_path / "bad.toml"
    bad.write_text(good.read_text() + '[method]\ntol = 0.0\n')
    assert main(["schema", str(bad)]) == 2
    assert "field 'method.tol' is refused: tol must be a positive number" in capsys.readouterr().err


def test_schema_command_validates_the_result_folders_of_assess_and_sweep(tmp_path, capsys, thrust_result):
    """`formfind schema OUTDIR` on a folder of assess (one result folder per state) or sweep (variants/<key>/)
    said "cannot read it (No such file or directory)": it validates each result folder they hold now, and a
    damaged one is named. A folder of another command is named as such."""
    import shutil

    from formfind.cli import main
    assess = tmp_path / "assess"
    (assess / "feasible").mkdir(parents=True)
    (assess / "assess.json").write_text("{}")
    for name in ("feasible", "min_thrust"):
        shutil.copytree(thrust_result, assess / name, dirs_exist_ok=True)
    sweep = tmp_path / "sweep"
    (sweep / "variants").mkdir(parents=True)
    (sweep / "sweep.json").write_text("{}")
    shutil.copytree(thrust_result, sweep / "variants" / "0123abcd")
    assert main(["schema", str(assess), str(sweep)]) == 0
    out = capsys.readouterr().out
    assert out.count("valid result") == 3 and "min_thrust" in out and "0123abcd" in out, out
    doc = json.loads((assess / "min_thrust" / "result.json").read_text())
    del doc["residual_max_rel"]
    (assess / "min_thrust" / "result.json").write_text(json.dumps(doc))
    assert main(["schema", str(assess)]) == 2
    err = capsys.readouterr().err
    assert "min_thrust" in err and "residual_max_rel" in err, err
    compare = tmp_path / "compare"
    compare.mkdir()
    (compare / "comparison.json").write_text("{}")
    assert main(["schema", str(compare)]) == 2
    assert "the folder of formfind compare holds comparison.json" in capsys.readouterr().err


def test_schema_command_names_a_file_it_does_not_validate(tmp_path, capsys, thrust_result):
    """`formfind schema out/vault/forces.csv` said "cannot parse it (Expecting value: line 1 column 1 (char 0));
    fix the syntax", as if a JSON file were damaged: a file that is no spec or result is named as such, with the
    result folder it sits in."""
    from formfind.cli import main
    assert main(["schema", str(thrust_result / "forces.csv")]) == 2
    err = capsys.readouterr().err
    assert (f"{thrust_result / 'forces.csv'}: formfind schema validates specs (.toml, .json) and results "
            f"(result.json or a result folder), not .csv files; give its folder ({thrust_result})") in err, err
    assert main(["schema", str(thrust_result / "result.json")]) == 0
