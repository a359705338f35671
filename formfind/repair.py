"""Mesh repair: weld an unwelded export and join its T-junctions, so that forces pass across its seams.

``formfind repair INPUT -o OUTDIR`` reads a mesh file (any format ``solve`` reads, in ``--units``, turned z up by
``--up``), and writes ``OUTDIR/<stem>.obj`` (metres, z up, vertex order kept where nothing was welded) and
``OUTDIR/repair.json``, the record of what was done:

==========================  ==========================================================================================
field                       meaning
==========================  ==========================================================================================
``welded_vertices``         vertices merged into a coincident one (:attr:`PolygonMesh.unwelded_pairs`,
                            :meth:`PolygonMesh.welded`: vertex indices are renumbered)
``joined_t_junctions``      vertices made a corner of the face whose edge they lie on
                            (:attr:`PolygonMesh.t_junctions`, :meth:`PolygonMesh.split_t_junctions`: indices kept)
``zero_area_faces``         faces without area left as they are (:attr:`PolygonMesh.zero_area_faces`): removing a
                            face changes the structure, so that is the designer's call
``n_vertices``, ...         the sizes before (``input``) and after (``output``)
==========================  ==========================================================================================

Welding comes first (a T-junction of an unwelded mesh is not searched), then the T-junctions. A file that also
carries supports, vertex loads or force densities (``.sss``, COMPAS, a formfind ``.vtp``) is refused: an OBJ
cannot carry them, and welding would renumber them; repair such a file in the modelling tool, or in Python
(``mesh.welded()``, ``mesh.split_t_junctions()``) and give its supports again.

Examples
--------
>>> import numpy as np, tempfile, pathlib, warnings
>>> from formfind.mesh import PolygonMesh
>>> from formfind.io import write_obj
>>> v = [[0, 0, 0], [1, 0, 0], [1, 2, 0], [0, 2, 0], [2, 0, 0], [2, 1, 0], [1, 1, 0], [2, 2, 0]]
>>> with warnings.catch_warnings():
...     warnings.simplefilter("ignore")         # validation names the T-junction at vertex 6
...     mesh = PolygonMesh.from_faces(v, [[0, 1, 2, 3], [1, 4, 5, 6], [6, 5, 7, 2]])
>>> repaired, record = repair_mesh(mesh)
>>> record["joined_t_junctions"], repaired.faces[0].tolist()
(1, [0, 1, 6, 2, 3])
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from . import __version__
from .errors import OptionError
from .mesh import PolygonMesh

__all__ = ["repair_mesh", "main"]

#: At most this many faces without area are listed in repair.json (all are counted).
LISTED_FACES = 100


def _sizes(mesh: PolygonMesh) -> dict:
    return {"n_vertices": mesh.n_vertices, "n_faces": mesh.n_faces, "n_edges": mesh.n_edges,
            "n_boundary_loops": len(mesh.boundary_loops)}


def repair_mesh(mesh: PolygonMesh) -> tuple[PolygonMesh, dict]:
    """Weld ``mesh``'s unwelded seams, then join its T-junctions: ``(repaired mesh, record)``.

    ``record`` holds ``welded_vertices`` (merged into a coincident vertex), ``joined_t_junctions``,
    ``zero_area_faces`` (count and the first :data:`LISTED_FACES` indices of the repaired mesh, not repaired),
    and the sizes ``input`` and ``output``. A mesh without anything to repair is returned as it is.
    """
    record = {"input": _sizes(mesh)}
    welded = mesh
    if len(mesh.unwelded_pairs):
        welded = mesh.welded()
    record["welded_vertices"] = mesh.n_vertices - welded.n_vertices
    joined = welded.split_t_junctions()
    record["joined_t_junctions"] = int(len(welded.t_junctions))
    zero = joined.zero_area_faces
    record["zero_area_faces"] = {"count": int(len(zero)), "first": zero[:LISTED_FACES].tolist()}
    record["output"] = _sizes(joined)
    return joined, record


def _summary_line(name: str, record: dict, target: Path) -> str:
    done = []
    if record["welded_vertices"]:
        done.append(f"welded {record['welded_vertices']} coincident vertices ({record['input']['n_vertices']} -> "
                    f"{record['output']['n_vertices']})")
    if record["joined_t_junctions"]:
        done.append(f"joined {record['joined_t_junctions']} T-junctions")
    what = "; ".join(done) if done else "nothing to weld or join"
    zero = record["zero_area_faces"]["count"]
    left = f"; {zero} faces without area left as they are" if zero else ""
    return f"repair {name}: {what}{left} -> {target} (m, z up)"


def add_arguments(parser):
    """The options of ``formfind repair`` (and ``python -m formfind.repair``)."""
    from .options import add_mesh_file_arguments
    parser.add_argument("input", help="mesh file (.obj .off .ply .stl .vtk .vtu .vtp, COMPAS .json, Rhino .3dm, "
                                      ".dxf) without supports or loads of its own")
    parser.add_argument("-o", "--out", metavar="OUTDIR", help="output folder (written atomically; default "
                                                               "out/<stem>-repaired)")
    add_mesh_file_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print repair.json on stdout")
    parser.add_argument("--quiet", action="store_true", help="nothing on stderr")
    return parser


def main(args) -> int:
    """Run ``formfind repair`` for parsed ``args``: exit 0 when the repaired mesh is written (CONTRACT.md); a file
    that cannot be read, or that carries supports or loads, raises a FormfindInputError (exit 2, no folder)."""
    from .formats import read_mesh_file
    from .io import atomic_output_dir, atomic_write_text, check_output_dir, write_obj
    from .output import file_sha256
    path = Path(args.input)
    out = check_output_dir(args.out or f"out/{path.stem}-repaired")      # before reading, as every command does
    read = read_mesh_file(path, units=args.units or "m", up=args.up)
    carried = [name for name, value in (("supports", read.supports), ("vertex loads", read.loads),
                                        ("force densities", read.force_densities)) if value is not None]
    if carried:
        raise OptionError(f"{path} also carries {' and '.join(carried)}, which the repaired OBJ cannot (and "
                          f"welding renumbers the vertices): repair it in the modelling tool, or in Python "
                          f"(mesh.welded(), mesh.split_t_junctions()) and give its supports again")
    repaired, record = repair_mesh(read.mesh)
    record = {"kind": "repair", "formfind": __version__, "input_file": str(path),
              "input_sha256": file_sha256(path), "units": read.units, "up": args.up or "z",
              "command": "formfind " + " ".join(getattr(args, "argv", ["repair", str(path)])),
              "input_warnings": list(read.mesh.validation_warnings),
              "output_warnings": list(repaired.validation_warnings), **record,
              "files": [f"{path.stem}.obj", "repair.json"]}
    with atomic_output_dir(out) as tmp:
        write_obj(tmp / f"{path.stem}.obj", repaired)
        atomic_write_text(tmp / "repair.json", json.dumps(record, indent=1) + "\n")
    if args.json:
        print(json.dumps(record))
    if not args.quiet:
        print(_summary_line(path.name, record, out / f"{path.stem}.obj"), file=sys.stderr)
    return 0


def _module_main(argv=None) -> int:
    """``python -m formfind.repair [ARGS]``: the same options, messages and exit codes as ``formfind repair``."""
    import argparse
    from .cli import run_command      # the command line's error contract, as `formfind repair` has it
    parser = add_arguments(argparse.ArgumentParser(prog="python -m formfind.repair",
                                                   description="weld a mesh file and join its T-junctions"))
    args = parser.parse_args(argv)
    args.argv = ["repair", *(sys.argv[1:] if argv is None else argv)]
    return run_command(main, args, prog="formfind repair")


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(_module_main())
