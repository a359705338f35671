"""Masonry assessment (Heyman's safe theorem): classical arch, catalogue vaults, certificates, errors, CLI."""
import argparse
import json

import numpy as np
import pytest

from formfind import assess as A
from formfind.errors import LoadError, OptionError, SupportError
from formfind.metrics import residual_max_rel


def _exact(vault, st):
    """Independent check of a state: CONTRACT residual, loads, bounds at its beta (to 1e-9)."""
    target = np.zeros((vault.n, 3))
    target[:, 2] = -vault.loads
    free = vault.free
    assert residual_max_rel(st.vertices, st.weights, vault.mesh.edges, free, target) <= 1e-9
    assert np.allclose(st.vertices[:, :2], vault.mesh.vertices[:, :2])  # the plan is kept
    zl, zu, _ = vault.bounds(st.beta)
    z = st.vertices[:, 2]
    b = free.copy()
    if vault.support_heights == "free":
        b[vault.supports] = True
    assert np.all(z[b] >= zl[b] - 1e-9) and np.all(z[b] <= zu[b] + 1e-9)
    act = st.weights[vault.mesh.edges[:, 0] != vault.mesh.edges[:, 1]]
    assert np.all(act >= vault.q_min - 1e-9) and np.all(act <= vault.q_max + 1e-9)
    assert st.bounds_ok and st.excursion_max <= 1e-9


def test_semicircular_arch_min_thickness_matches_milankovitch():
    ratio, st, vault = A.arch_min_thickness(n_voussoirs=60)
    assert abs(ratio / 0.1075 - 1.0) < 0.02
    assert st.status == "ok" and st.residual_max_rel <= 1e-9 and st.bounds_ok
    # the network lies on the joints of the thinnest arch, within to 1e-9 (independent check of the joints)
    a, b = vault.joint_ends(st.beta)
    x = st.vertices
    e = vault.mesh.edges[vault.joints["edge"]]
    for P, sign in ((a, 1.0), (b, -1.0)):
        t = (P[:, 0] - x[e[:, 0], 0]) / (x[e[:, 1], 0] - x[e[:, 0], 0])
        h = (1 - t) * x[e[:, 0], 2] + t * x[e[:, 1], 2]
        assert np.all(sign * (P[:, 2] - h) <= 1e-9)
    # a thinner arch cannot stand: min thrust finds nothing, feasibility says where and by how much
    thin = A.semicircular_arch(60, 1.0, 0.97 * ratio)
    fe = A.feasibility(thin, A.AssessOptions(pattern="fixed"))
    assert fe.status == "infeasible" and fe.excursion_max > 1e-6
    assert 0 <= fe.worst_vertex < thin.n and "vertex" in fe.message
    assert fe.residual_max_rel <= 1e-9  # the least-excursion network itself is an exact equilibrium
    mt = A.min_thickness(thin, A.AssessOptions(pattern="fixed"))
    assert mt.beta > 1.0


def test_arch_thrust_extremes_and_edge_bounds():
    arch = A.semicircular_arch(48, 1.0, 0.15)
    opts = A.AssessOptions(pattern="fixed")
    lo, hi = A.thrust_extremes(arch, opts)
    fe = A.feasibility(arch, opts)
    for st in (lo, hi):
        assert st.status == "ok" and st.residual_max_rel <= 1e-9 and st.bounds_ok
    assert lo.thrust <= fe.thrust + 1e-9 <= hi.thrust + 2e-9
    assert lo.thrust < 0.95 * hi.thrust
    # an upper force-density bound below the max-thrust state's caps the thrust
    qmax = 0.9 * hi.weights.max()
    capped = A.Vault(arch.mesh, arch.supports, arch.loads, arch.z_lower, arch.z_upper, q_max=qmax,
                     joints=arch.joints)
    hi2 = A.thrust_extremes(capped, opts)[1]
    assert hi2.status == "ok" and hi2.weights.max() <= qmax + 1e-9 and hi2.thrust < hi.thrust


@pytest.fixture(scope="module")
def pavilion():
    return A.vault_from_structure("pavilion-vault", size=64, thickness=0.3)


def test_catalogue_vault_extremes_bracket_every_feasible_network(pavilion):
    v = pavilion
    st = A.assess(v, load_cases=("asym:2", "point:2,0:15"))
    lo, hi, fe = st["min_thrust"][1], st["max_thrust"][1], st["feasible"][1]
    for key, (_, s, vv) in st.items():
        if s.status == "ok":
            _exact(vv, s)
    assert fe.status == "ok" and lo.status == "ok" and hi.status == "ok"
    # any feasible network: the feasibility state, the exact LP states of other patterns, the min-thickness state
    fixed = A.AssessOptions(pattern="fixed")
    others = [fe, A.feasibility(v, fixed)]
    for s in others:
        if s.status == "ok":
            assert lo.thrust <= s.thrust * (1 + 1e-9) and s.thrust <= hi.thrust * (1 + 1e-9)
    assert lo.thrust < hi.thrust
    mt = st["min_thickness"][1]
    assert mt.status == "ok" and 0 < mt.beta < 1.0
    _exact(v, mt)


def test_too_thin_vault_is_reported_with_the_place(pavilion):
    mt = A.min_thickness(pavilion)
    thin = A.vault_from_structure("pavilion-vault", size=64, thickness=0.3 * mt.beta * 0.5)
    fe = A.feasibility(thin)
    assert fe.status == "infeasible" and fe.excursion_max > 1e-6
    k = fe.worst_vertex
    zl, zu, _ = thin.bounds(1.0)
    z = fe.vertices[k, 2]
    assert max(zl[k] - z, z - zu[k]) == pytest.approx(fe.excursion_max, rel=1e-9, abs=1e-12)
    assert f"vertex {k}" in fe.message and fe.residual_max_rel <= 1e-9
    assert A.min_thickness(thin, A.AssessOptions(pattern="fixed")).beta > 1.0


def test_dome_states_exact():
    v = A.vault_from_structure("dome-quad", size=80, thickness=0.25, offset="normal")
    lo, hi = A.thrust_extremes(v)
    for s in (lo, hi):
        assert s.status == "ok"
        _exact(v, s)
    assert lo.thrust < hi.thrust


@pytest.mark.parametrize("spec, message", [
    # each said only "bad load case ...; use one of self, asym:Q, point:X,Y:P, snow:Q"
    ("point:5:10", r"'point:5:10': the plan point '5' is not two numbers X,Y; write it as point:X,Y:P \(P kN"),
    ("point:0,0:x", "the load 'x' is not a number; write it as point:X,Y:P"),
    ("point:0,0:-3", "P a finite number >= 0, got 0,0:-3"),
    ("snow", "'snow': Q is missing; write it as snow:Q"),
    ("asym:-1", "Q must be a finite number >= 0, got -1; write it as asym:Q"),
    ("self:3", "self takes no value"),
    ("poitn:0,0:5", r"unknown kind 'poitn' \(did you mean 'point'\?\); use one of self, asym:Q"),
    # off the vault: it loaded the nearest free vertex, however far (100,100 on the 10 m pavilion vault: 136 m)
    ("point:100,0:5", r"the plan point 100,0 lies off the vault, whose plan spans x -1\.2\.\.1\.2, y 0\.\.0 m \(its "
                      r"nearest free vertex, 20, is 99 m away\); write it as point:X,Y:P"),
])
def test_a_bad_load_case_names_the_part_that_is_wrong(spec, message):
    arch = A.semicircular_arch(20, 1.0, 0.2)
    with pytest.raises(OptionError, match=rf"bad load case .*{message}"):
        A.load_case_loads(arch, spec)
    F, label = A.load_case_loads(arch, "point:0,0:50")
    assert label.startswith("point load 50 kN at vertex") and F.sum() == pytest.approx(arch.loads.sum() + 50)


def test_one_load_case_string_is_one_case_and_bad_cases_come_first(monkeypatch):
    """``assess(v, "asym:2")`` read the string character by character ("unknown kind 'a'"), and a bad case in a
    list was refused only after the four self-weight states had been solved."""
    v = A.vault_from_structure("pavilion-vault", size=25, thickness=0.3)
    out = A.assess(v, "asym:2")
    assert list(out) == ["feasible", "min_thrust", "max_thrust", "min_thickness", "case-1"]
    assert out["case-1"][0].startswith("asymmetric live load 2 kN/m2")
    solved = []
    monkeypatch.setattr(A, "feasibility", lambda *a, **k: solved.append(1))
    with pytest.raises(OptionError, match=r"bad load case 'wind:2': unknown kind 'wind'"):
        A.assess(v, ["asym:2", "wind:2"])
    assert not solved


@pytest.mark.parametrize("thickness", ["0.3", "abc", float("inf"), True, -1.0, 0])
def test_a_vault_refuses_a_thickness_that_is_no_positive_number(thickness):
    """``vault_from_structure(..., thickness="0.3")`` read the text as a number and "abc" was float()'s raw
    ValueError, from both builders; the catalogue path took an infinite thickness. Each is a LoadError now."""
    with pytest.raises(LoadError, match=r"thickness must be a positive number of metres, got "):
        A.vault_from_structure("pavilion-vault", size=25, thickness=thickness)
    mesh = A.vault_from_structure("pavilion-vault", size=25, thickness=0.3).mesh
    with pytest.raises(LoadError, match=r"thickness must be a positive number of metres, got "):
        A.vault_from_mesh(mesh, "outer", thickness)


def test_errors():
    arch = A.semicircular_arch(20, 1.0, 0.2)
    with pytest.raises(OptionError, match="load case"):
        A.load_case_loads(arch, "wind:3")
    with pytest.raises(OptionError, match="n_voussoirs"):
        A.semicircular_arch(2)
    with pytest.raises(SupportError, match="no supports"):
        A.Vault(arch.mesh, [], arch.loads, arch.z_lower, arch.z_upper)
    with pytest.raises(OptionError, match="pattern"):
        A.AssessOptions(pattern="best")
    with pytest.raises(OptionError, match="q_min <= q_max"):
        A.Vault(arch.mesh, arch.supports, arch.loads, arch.z_lower, arch.z_upper, q_min=1.0, q_max=0.5)
    with pytest.raises(OptionError, match="pattern='fixed'"):
        A.feasibility(A.semicircular_arch(20, 1.0, 0.05))  # joints: the LPs only, said so


def test_cli_main_writes_states_and_table(tmp_path):
    p = argparse.ArgumentParser()
    A.add_arguments(p)
    out = tmp_path / "arch"
    rc = A.main(p.parse_args(["semicircular-arch", "--size", "30", "--thickness", "0.15", "--load-case",
                              "point:0.5,0:0.5", "-o", str(out), "--quiet"]))
    assert rc == 0
    doc = json.loads((out / "assess.json").read_text())
    keys = [r["key"] for r in doc["states"]]
    assert keys == ["feasible", "min_thrust", "max_thrust", "min_thickness", "case-1"]
    assert "| self-weight: minimum thrust | ok |" in (out / "assess.md").read_text()
    for k in keys:
        assert (out / k / "result.json").exists() and (out / k / "section.png").exists()
        # the manifest is what the state's folder holds (section.png, drawn after the folder, was missing)
        saved = json.loads((out / k / "result.json").read_text())
        assert saved["files"] == sorted(f.name for f in (out / k).iterdir()), saved["files"]
        assert saved["assess"]["key"] == k
        assert 'src="section.png"' in (out / k / "report.html").read_text()
    r = json.loads((out / "min_thrust" / "result.json").read_text())
    assert r["residual_max_rel"] <= 1e-9
    with pytest.raises(OptionError, match="thickness"):
        A.main(p.parse_args(["semicircular-arch", "--thickness", "-1"]))
    # the classical arch's own supports, section and pattern: options that would set them were dropped without a
    # word, and --unit-weight was not passed (the thrust scales with it; the minimum thickness does not)
    for extra, named in ((["--supports", "outer"], "--supports"), (["--time-limit", "5"], "--time-limit"),
                         (["--offset", "normal"], "--offset normal"), (["--support-heights", "fixed"],
                                                                       "--support-heights fixed")):
        with pytest.raises(OptionError, match=rf"^{named}: semicircular-arch is the classical set-up .* drop "
                                              rf"{named.split()[0]}$"):
            A.main(p.parse_args(["semicircular-arch", "--size", "30", "--thickness", "0.15", *extra]))
    with pytest.raises(OptionError, match=r"^--time-limit bounds each IPOPT solve, and --pattern fixed runs the "
                                          r"exact LPs only: drop --time-limit, or use --pattern optimise$"):
        A.main(p.parse_args(["pavilion-vault", "--size", "100", "--thickness", "0.3", "--pattern", "fixed",
                             "--time-limit", "5"]))
    heavy = tmp_path / "heavy"
    assert A.main(p.parse_args(["semicircular-arch", "--size", "30", "--thickness", "0.15", "--unit-weight", "25",
                                "-o", str(heavy), "--quiet", "--no-pictures"])) == 0
    thrust = {d: {r["key"]: r["thrust"] for r in json.loads((d / "assess.json").read_text())["states"]}
              for d in (out, heavy)}
    assert thrust[heavy]["max_thrust"] == pytest.approx(1.25 * thrust[out]["max_thrust"], rel=1e-9)


def test_assess_takes_a_mesh_file(tmp_path, capsys):
    """`formfind assess` took catalogue names and specs only ("unknown structure 'shell.obj'"): a designer's mesh
    file is the middle surface, supported by --supports (default outer), loaded by --thickness x --unit-weight.
    The catalogue vault written to OBJ gives the catalogue's own loads and, assessed, the same thrusts."""
    from formfind.cli import main
    from formfind.io import write_obj
    from formfind.structures import load_structure
    st = load_structure("pavilion-vault", size=80)
    mine = A.vault_from_mesh(st.mesh, st.supports, 0.3, st.unit_weight)
    theirs = A.vault_from_structure(st, thickness=0.3)
    assert np.array_equal(mine.supports, theirs.supports) and np.allclose(mine.loads, theirs.loads, rtol=1e-14)
    assert np.allclose(A.vault_from_mesh(st.mesh, "outer", 0.3, 2 * st.unit_weight).loads, 2 * theirs.loads)
    path = tmp_path / "vault.obj"
    write_obj(path, st.mesh)
    docs = {}
    for label, source in (("catalogue", ["pavilion-vault", "--size", "80"]), ("file", [str(path)])):
        out = tmp_path / label
        assert main(["assess", *source, "--thickness", "0.3", "--pattern", "fixed", "-o", str(out),
                     "--no-pictures", "--quiet"]) == 0
        docs[label] = {r["key"]: r for r in json.loads((out / "assess.json").read_text())["states"]}
    for key, figure in (("feasible", "thrust"), ("feasible", "excursion_max"), ("min_thickness", "beta"),
                        ("min_thickness", "thrust")):
        assert docs["file"][key][figure] == pytest.approx(docs["catalogue"][key][figure], rel=1e-9)
    # options that would be ignored or make no sense are refused (exit 2, one line)
    for args, needle in (([str(path), "--size", "300"], "--size 300"), (["pavilion-vault", "--units", "mm"],
                         "drop --units"), ([str(path), "--unit-weight", "-2"], "--unit-weight"),
                         ([str(path), "--supports", "near:0,0,0:-1"], "radius")):
        assert main(["assess", *args, "--thickness", "0.3", "-o", str(tmp_path / "never")]) == 2
        err = capsys.readouterr().err
        assert needle in err and err.count("\n") == 1 and not (tmp_path / "never").exists()


def test_parabolic_catalogue_arch_is_funicular_at_zero_thickness(monkeypatch):
    """The catalogue arch (a parabola under a uniform load per plan length) is its own funicular: its minimum
    thickness is exactly 0, found in a few dozen LPs (the relative bisection used to halve its upper end into
    underflow: 1075 LPs, 12 s), with the closed-form thrust 2 q L^2 / (8 f) (both supports); and the pattern
    optimisation's NLP runs on it (its y rows are 0 = 0: CasADi refused the constraint vector, a raw traceback)."""
    vault = A.vault_from_structure("arch", thickness=0.3)
    calls = []
    lp = A.pattern_lp
    monkeypatch.setattr(A, "pattern_lp", lambda *a, **k: calls.append(k.get("beta")) or lp(*a, **k))
    st = A.min_thickness(vault, A.AssessOptions(pattern="fixed"))
    assert st.status == "ok" and st.beta == 0.0 and calls[-1] == 0.0 and len(calls) <= 40
    q, span, rise = 10.0, 10.0, 3.0
    assert st.thrust == pytest.approx(2 * q * span ** 2 / (8 * rise), rel=1e-9)
    _exact(vault, st)
    lo, hi = A.thrust_extremes(vault)
    for s in (lo, hi):
        assert s.status == "ok" and not str(s.info.get("ipopt_status", "")).startswith("error")
        _exact(vault, s)
    assert lo.thrust < st.thrust < hi.thrust


@pytest.mark.parametrize("kwargs, message", [
    (dict(tol="x"), "tol must be a positive number, got 'x'"),     # a raw TypeError before
    (dict(beta_tol=-1), "beta_tol must be a positive number, got -1"),
    (dict(max_iter=2.5), "max_iter must be a whole number >= 0, got 2.5"),   # accepted before
    (dict(time_limit=-5), "time_limit must be a positive number, got -5"),   # accepted before
])
def test_assess_options_of_the_wrong_kind(kwargs, message):
    with pytest.raises(OptionError, match=message):
        A.AssessOptions(**kwargs)


def test_a_vault_in_site_coordinates_is_assessed_as_at_the_origin():
    """A vault at (2.6e6, 1.2e6, 430) m: its self-weight came from shoelace sums of the absolute coordinates (8e-4
    off) and its programs ran there, so the minimum thrust was 577 kN instead of 499 and the minimum thickness
    infeasible. The same mesh moved (exactly) to the origin gives the same loads, thrusts and thickness now; the
    states are in the input's coordinates, with the frame recorded and the place of an excursion named there."""
    site = np.array([2.6e6, 1.2e6, 430.0])
    mesh = A.vault_from_structure("pavilion-vault", size=64, thickness=0.3).mesh
    far_mesh = mesh.with_vertices(mesh.vertices + site)
    near_mesh = far_mesh.with_vertices(far_mesh.vertices - site)     # exact: the same vault, at the origin
    far, near = A.vault_from_mesh(far_mesh, "outer", 0.3), A.vault_from_mesh(near_mesh, "outer", 0.3)
    np.testing.assert_allclose(far.loads, near.loads, rtol=1e-12)
    for solve in (lambda v: A.thrust_extremes(v)[0], lambda v: A.thrust_extremes(v)[1]):
        a, b = solve(far), solve(near)
        assert a.status == b.status == "ok" and a.thrust == pytest.approx(b.thrust, rel=1e-6)
        np.testing.assert_array_equal(a.vertices[:, :2], far_mesh.vertices[:, :2])   # (heights: not unique)
        assert a.info["local_frame_origin"][:2] == pytest.approx(site[:2], rel=1e-5) and a.exact
        _exact(far, a)
    a, b = A.min_thickness(far), A.min_thickness(near)
    assert a.beta == pytest.approx(b.beta, rel=1e-5) and 0 < a.beta < 1
    thin = A.vault_from_mesh(far_mesh, "outer", 0.3 * a.beta * 0.5)
    fe = A.feasibility(thin)
    k = fe.worst_vertex
    x_named = np.format_float_positional(far_mesh.vertices[k, 0], precision=3, trim="-")
    assert fe.status == "infeasible" and f"vertex {k} (x = {x_named}, y = 1" in fe.message and x_named[:4] == "2600"


@pytest.mark.parametrize("shift", [(0.0, 0.0, 0.0), (0.82, -1.38, -2.75), (0.64, 1.38, 0.26)])
def test_min_thickness_is_a_certificate_not_an_lp_tolerance_away(shift):
    """The bisection's LP holds the section to its own tolerance, so the exact state at its end left it by a few
    nm, and the pavilion vault at 144 vertices (moved by these shifts) got the verdict "infeasible" at beta 0.70:
    the exact state is now checked at a beta raised by beta_tol (4x more each time), which it certifies, and a
    thinner state that leaves the section no longer beats one within it."""
    v0 = A.vault_from_structure("pavilion-vault", size=144, thickness=0.3)
    v = A.vault_from_mesh(v0.mesh.with_vertices(v0.mesh.vertices - np.asarray(shift)), "outer", 0.3)
    st = A.min_thickness(v)
    assert st.status == "ok" and 0.70 < st.beta < 0.71
    assert st.info.get("beta_raised", 0.0) <= 1e-4
    _exact(v, st)


def test_a_plan_without_a_compression_pattern_gets_advice_that_applies_to_an_assessment():
    """`formfind assess cross-vault` (a groin vault on its four corners, a square grid plan with straight free
    edges) is refused, rightly: the plan has no compression-only network. The message ended with the fixed-plan
    solver's advice for form finding, to use the moving plan ("no --fixed-plan"), an option assess does not
    have; it now says that an assessment keeps the plan and names --supports."""
    vault = A.vault_from_structure("cross-vault", size=120, thickness=0.3)
    with pytest.raises(SupportError) as exc:
        A.feasibility(vault)
    message = str(exc.value)
    assert message.startswith("no compression pattern on this plan: free vertices ")
    assert "no compression-only equilibrium" not in message     # the verdict once, not twice
    assert "--supports" in message and "keeps the structure's plan" in message
    assert "fixed_plan" not in message and "--fixed-plan" not in message


def _strict_json(text: str):
    """json.loads that refuses NaN and Infinity, as jq and JavaScript do (RFC 8259 has neither)."""
    def refuse(constant):
        raise ValueError(f"not JSON: {constant}")
    return json.loads(text, parse_constant=refuse)


def test_an_infeasible_assessment_writes_valid_json(tmp_path):
    """A pavilion vault 1 cm thick has no network within its section: the minimum and maximum thrust states have
    no thrust and no residual, which assess.json and their result.json wrote as NaN and Infinity (Python reads
    them, jq and JavaScript do not) and assess.md as 'nan' and 'inf'. Now null, and '-' in the table."""
    from formfind.assess import write_assessment
    from formfind.output import json_text
    v = A.vault_from_structure("pavilion-vault", size=100, thickness=0.01)
    states = {"feasible": A.feasibility(v)}
    states["min_thrust"], states["max_thrust"] = A.thrust_extremes(v)
    assert states["min_thrust"].status == "infeasible" and not np.isfinite(states["min_thrust"].thrust)
    labels = {"feasible": "feasibility", "min_thrust": "minimum thrust", "max_thrust": "maximum thrust"}
    write_assessment({k: (f"self-weight: {labels[k]}", st, v) for k, st in states.items()}, tmp_path / "a",
                     pictures=False)
    doc = _strict_json((tmp_path / "a" / "assess.json").read_text())
    row = next(s for s in doc["states"] if s["key"] == "min_thrust")
    assert row["status"] == "infeasible" and row["thrust"] is None and row["residual_max_rel"] is None
    _strict_json((tmp_path / "a" / "feasible" / "result.json").read_text())
    table = (tmp_path / "a" / "assess.md").read_text()
    assert "nan" not in table and "inf |" not in table
    assert "| self-weight: minimum thrust | infeasible | - | 1 | - |" in table
    assert _strict_json(json_text({"a": [np.nan, np.float32(np.inf), 1.5], "b": (np.int64(2), -np.inf)})) == \
        {"a": [None, None, 1.5], "b": [2, None]}


def test_a_state_without_a_network_writes_no_result_folder(tmp_path, capsys):
    """The minimum and maximum thrust of a section no network fits (a pavilion vault 1 cm thick) have no network:
    their folders held the input mesh as network.obj with zero forces, network.png drew it with its reactions and
    section.png drew it as the network, within the section. They are not written now; their rows say so, and the
    feasibility state (the network that leaves the section least) keeps its folder."""
    from formfind.cli import main
    from formfind.output import nested_result_folders
    out = tmp_path / "a"
    assert main(["assess", "pavilion-vault", "--size", "100", "--thickness", "0.01", "--quiet", "-o", str(out)]) == 0
    doc = json.loads((out / "assess.json").read_text())
    folders = {row["key"]: row["folder"] for row in doc["states"]}
    assert folders == {"feasible": "feasible", "min_thrust": None, "max_thrust": None,
                       "min_thickness": "min_thickness"}
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == ["feasible", "min_thickness"]
    assert [p.name for p in nested_result_folders(out)] == ["feasible", "min_thickness"]
    assert (out / "feasible" / "section.png").is_file() and (out / "feasible" / "network.obj").is_file()
    row = next(r for r in doc["states"] if r["key"] == "min_thrust")
    assert row["message"].startswith("no network within the section was found")


def test_unlikely_thickness_and_unit_weight_are_warned_of(tmp_path, capsys):
    """``formfind assess --thickness 3 --unit-weight 2000`` on a 10 m vault (metres and kN/m3 mixed up with other
    units) assessed it as given without a word; the two warnings form finding gives are on stderr now."""
    from formfind.cli import main
    code = main(["assess", "pavilion-vault", "--size", "100", "--thickness", "3", "--unit-weight", "2000",
                 "--no-pictures", "-o", str(tmp_path / "a")])
    err = capsys.readouterr().err
    assert code == 0
    assert "warning: the unit weight 2000 kN/m3 is more than any building material's" in err, err
    assert "warning: the thickness 3 m is 0.3 of the plan's extent (10 m), too thick for a shell" in err, err
    assert main(["assess", "pavilion-vault", "--size", "100", "--thickness", "0.3", "--no-pictures",
                 "-o", str(tmp_path / "b")]) == 0
    assert "warning" not in capsys.readouterr().err


def test_json_on_stdout_is_valid_json_too(tmp_path, capsys):
    """``formfind assess ... --json`` printed the same NaN and Infinity as assess.json (and solve, param, compare
    and bench print their summaries the same way now)."""
    from formfind.cli import main
    code = main(["assess", "pavilion-vault", "--size", "100", "--thickness", "0.01", "--json", "--quiet",
                 "--no-pictures", "-o", str(tmp_path / "a")])
    doc = _strict_json(capsys.readouterr().out)
    assert code == 0          # an infeasible verdict is an answer, not a failure
    assert {s["key"]: s["thrust"] for s in doc["states"]}["min_thrust"] is None
