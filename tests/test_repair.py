"""formfind repair: welding an unwelded export and joining its T-junctions, from the command line."""
from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import numpy as np

from formfind.cli import main
from formfind.errors import FormfindWarning
from formfind.io import read_obj, write_obj
from formfind.repair import _module_main, repair_mesh
from formfind.structures import load_structure


def _refined_middle():
    """A 3 x 3 grid of unit quads whose middle face is four finer ones: 4 T-junctions on its neighbours' edges
    (and the same mesh joined: the four neighbours as pentagons)."""
    grid = {(i, j): 4 * j + i for j in range(4) for i in range(4)}
    v = [[i, j, 0.0] for j in range(4) for i in range(4)] + [[1.5, 1, 0], [2, 1.5, 0], [1.5, 2, 0], [1, 1.5, 0],
                                                             [1.5, 1.5, 0]]
    v = np.asarray(v)
    v[:, 2] = 1.0 - 0.1 * ((v[:, 0] - 1.5) ** 2 + (v[:, 1] - 1.5) ** 2)
    q = lambda i, j: [grid[(i, j)], grid[(i + 1, j)], grid[(i + 1, j + 1)], grid[(i, j + 1)]]
    faces = [q(i, j) for j in range(3) for i in range(3) if (i, j) != (1, 1)]
    faces += [[5, 16, 20, 19], [16, 6, 17, 20], [20, 17, 10, 18], [19, 20, 18, 9]]
    return v, faces


def _unwelded(mesh):
    vertices, faces = [], []
    for f in mesh.faces:
        faces.append(list(range(len(vertices), len(vertices) + len(f))))
        vertices.extend(mesh.vertices[f].tolist())
    return np.asarray(vertices), faces


def test_repair_joins_t_junctions(tmp_path, capsys):
    """The repaired OBJ is the mesh with each T vertex a corner of the face beside it, vertex indices kept: it
    reads without the warning and solves as one piece; repair.json records what was done."""
    v, faces = _refined_middle()
    src = tmp_path / "model.obj"
    write_obj(src, (v, faces))
    out = tmp_path / "fixed"
    assert main(["repair", str(src), "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "warning: " in err and "4 vertices lie on a boundary edge" in err      # what reading found
    assert f"repair model.obj: joined 4 T-junctions -> {out / 'model.obj'} (m, z up)" in err
    with warnings.catch_warnings():
        warnings.simplefilter("error", FormfindWarning)
        fixed = read_obj(out / "model.obj")
    np.testing.assert_array_equal(fixed.vertices, v)
    assert fixed.face_degrees.tolist() == [4, 5, 4, 5, 5, 4, 5, 4, 4, 4, 4, 4] and len(fixed.boundary_loops) == 1
    record = json.loads((out / "repair.json").read_text())
    assert record["kind"] == "repair" and record["joined_t_junctions"] == 4 and record["welded_vertices"] == 0
    assert record["input"]["n_boundary_loops"] == 5 and record["output"]["n_boundary_loops"] == 1
    assert record["zero_area_faces"] == {"count": 0, "first": []} and record["output_warnings"] == []
    assert record["files"] == ["model.obj", "repair.json"] and len(record["input_sha256"]) == 64


def test_repair_welds_an_unwelded_export(tmp_path, capsys):
    """Every face with its own corners (324 vertices for a 100-vertex vault): welded back to the vault."""
    mesh = load_structure("pavilion-vault", size=100).mesh
    v, faces = _unwelded(mesh)
    src = tmp_path / "unwelded.obj"
    write_obj(src, (v, faces))
    assert main(["repair", str(src), "-o", str(tmp_path / "fixed"), "--json"]) == 0
    captured = capsys.readouterr()
    record = json.loads(captured.out)
    assert record["welded_vertices"] == 224 and record["output"]["n_vertices"] == 100
    assert "welded 224 coincident vertices (324 -> 100)" in captured.err
    welded = read_obj(tmp_path / "fixed" / "unwelded.obj")
    assert welded.n_edges == mesh.n_edges and not welded.validation_warnings


def test_repair_of_a_sound_mesh_changes_nothing(tmp_path, capsys):
    mesh = load_structure("cross-vault", size=100).mesh
    src = tmp_path / "vault.obj"
    write_obj(src, mesh)
    assert _module_main([str(src), "-o", str(tmp_path / "same")]) == 0
    assert "nothing to weld or join" in capsys.readouterr().err
    same = read_obj(tmp_path / "same" / "vault.obj")
    np.testing.assert_array_equal(same.vertices, mesh.vertices)
    np.testing.assert_array_equal(same.face_indices, mesh.face_indices)
    repaired, record = repair_mesh(mesh)
    assert repaired is mesh and record["joined_t_junctions"] == 0 and record["welded_vertices"] == 0


def test_repair_refuses_a_file_with_supports_and_what_it_cannot_read(tmp_path, capsys):
    """An .sss file marks its supports (and stores loads): an OBJ cannot carry them and welding would renumber
    them, so it is exit 2 with the way out, and no folder is left; a missing file is exit 2 too."""
    base = Path(os.environ.get("FORMFIND_SHARED") or Path(__file__).resolve().parents[1].parent / "shared")
    path = base / "corpus" / "selfsupporting-sss" / "vault-pillar.sss"
    if path.is_file():
        assert main(["repair", str(path), "-o", str(tmp_path / "r")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "vault-pillar.sss also carries supports, which the repaired OBJ" in err
        assert "mesh.split_t_junctions()" in err and not (tmp_path / "r").exists()
    assert main(["repair", str(tmp_path / "none.obj"), "-o", str(tmp_path / "r")]) == 2
    assert "none.obj" in capsys.readouterr().err and not (tmp_path / "r").exists()
    v, faces = _refined_middle()
    write_obj(tmp_path / "m.obj", (v, faces))
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("mine")
    assert main(["repair", str(tmp_path / "m.obj"), "-o", str(tmp_path / "mine")]) == 2
    assert "formfind did not write" in capsys.readouterr().err
    assert (tmp_path / "mine" / "notes.txt").read_text() == "mine"
