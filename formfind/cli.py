"""The ``formfind`` command line: it parses arguments and calls the API, nothing more.

Exit codes (CONTRACT.md): 0 done and converged; 1 ran but did not converge or broke down (best state saved);
2 bad input or usage, an input too large for this machine's memory included (one line on stderr, no traceback, no
output folder); 130 interrupted.
"""
from __future__ import annotations

import argparse
import json
import re
import shlex
import sys
import warnings
from pathlib import Path

from . import __version__
from .errors import FormfindInputError, FormfindWarning, NumericalBreakdown
from .io import check_output_dir
from .options import add_mesh_file_arguments, did_you_mean, vertex_count

EXAMPLES = {
    "demo": "formfind demo -o out/demo",
    "structures": "formfind structures --json",
    "perfect": "formfind perfect mesh.obj --fixed boundary-all --tol 1e-8 -o out/perfect",
    "solve": "formfind solve pavilion-vault --size 2000 -o out/vault",
    "dual": "formfind dual out/vault",
    "render": "formfind render out/vault --view top",
    "bench": "formfind bench --sizes 1e3,1e4 -o bench-out",
}


# Subcommands that live in their own modules: (module, help, example). Their options are registered only when
# the subcommand is the one being run, so `formfind --help` does not import them.
PLUGINS = {
    "bench": ("formfind.bench", "benchmark against the factorisation floor and peers",
              "formfind bench --sizes 1e3,1e4 -o bench-out"),
    "assess": ("formfind.assess", "masonry assessment: thrust within the thickness, extreme thrusts, "
               "minimum thickness", "formfind assess pavilion-vault --thickness 0.3 -o out/assess"),
    "compare": ("formfind.compare", "the same structures through several methods, side by side",
                "formfind compare pavilion-vault cross-vault --sizes 200 -o out/compare"),
    "sweep": ("formfind.sweep", "parameter sweeps on one machine or a Dask cluster",
              "formfind sweep examples/sweep_vaults.toml -o out/sweep"),
    "param": ("formfind.param", "flip-free parameterization of a disc-like polygon mesh",
              "formfind param mesh.obj -o out/param"),
    "schema": ("formfind.schema", "JSON schemas of structure specs and results: write or validate",
               "formfind schema out/vault"),
    "repair": ("formfind.repair", "weld a mesh file's unwelded seams and join its T-junctions",
               "formfind repair model.obj -o out/model-repaired"),
}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # usage errors: one line, exit 2, with the nearest valid name for a typo
        sys.stderr.write(f"formfind: error: {message}{_usage_hint(self, message)} (see formfind --help)\n")
        raise SystemExit(2)


class _OneRule(argparse.Action):
    """An option with two names (perfect's ``--fixed`` / ``--supports``) given twice with different rules is
    refused: argparse kept the last one silently (``--fixed corners --supports outer`` held the outer boundary)."""

    def __call__(self, parser, namespace, values, option_string=None):
        before = getattr(namespace, self.dest, None)
        if before is not None and before != values:
            parser.error(f"{' and '.join(self.option_strings)} are one option, given twice: {before!r} and "
                         f"{values!r}; give one rule (combine rules with +, e.g. {before}+{values})")
        setattr(namespace, self.dest, values)


def _option_strings(parser: argparse.ArgumentParser) -> list[str]:
    """Every option string of ``parser`` and of its subcommands' parsers."""
    out = []
    for action in parser._actions:
        out += [o for o in action.option_strings if o.startswith("--")]
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                out += _option_strings(sub)
    return sorted(set(out))


def _usage_hint(parser: argparse.ArgumentParser, message: str) -> str:
    """`` (did you mean ...?)`` for argparse's "invalid choice" (a subcommand or an option's value) and
    "unrecognized arguments" (an option name) errors, or ``""``."""
    choice = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
    if choice:
        return did_you_mean(choice.group(1), re.findall(r"'([^']*)'", choice.group(2)))
    if message.startswith("unrecognized arguments:"):
        # the options of the subcommand run, not of them all: `sweep --no-pictures` was told "did you mean
        # '--no-pictures'?", an option of solve
        commands = _subcommand_parsers(parser)
        command = getattr(parser, "formfind_command", None)
        own = commands.get(command, parser)
        for token in message.split(":", 1)[1].split():
            if token.startswith("--"):
                name = token.split("=", 1)[0]
                hint = did_you_mean(name, _option_strings(own))
                if hint:
                    return hint
                others = [c for c, p in commands.items() if c != command and name in _option_strings(p)]
                if own is not parser and others:
                    return f" ({name} is an option of {', '.join(others)}, not of {command})"
    return ""


def _subcommand_parsers(parser: argparse.ArgumentParser) -> dict:
    """``{name: parser}`` of ``parser``'s subcommands ({} for a subcommand's own parser)."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _common(p, solver=True, units=True):
    p.add_argument("-o", "--out", metavar="OUTDIR", help="output folder (written atomically)")
    p.add_argument("--json", action="store_true", help="print the result summary as JSON on stdout")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--quiet", action="store_true", help="no progress or summary on stderr")
    g.add_argument("--verbose", action="store_true", help="more detail on stderr")
    if solver:
        p.add_argument("--tol", type=float, default=1e-6,
                       help="bound on the estimated distance to the fixed point, relative to the bbox diagonal")
        p.add_argument("--max-iters", type=int, default=5000, help="iteration cap")
        p.add_argument("--accel", choices=["auto", "anderson", "newton", "none"], default=None,
                       help="auto (thrust: Newton-Krylov up to 5000 edges, else Anderson; perfect: Anderson), "
                            "damped Newton-Krylov, safeguarded Anderson on log-weights, or the plain update (eq. 8)")
        p.add_argument("--backend", default="auto", help="sparse factorisation: auto, pardiso, cholmod, qdldl, splu")
        if units:     # demo solves a catalogue structure: a mesh file's unit has no meaning there
            add_mesh_file_arguments(p)
        p.add_argument("--time-limit", type=float, default=None, help="seconds")
        p.add_argument("--no-pictures", action="store_true", help="skip the PNG pictures")
        p.add_argument("--diagrams", choices=["auto", "all", "none"], default="auto",
                       help="the force diagram files: all; none; auto (default): all up to 2e5 edges, above that "
                            "all but force_diagram.svg and the COMPAS documents (formfind dual OUTDIR writes them)")
        p.add_argument("--resume", metavar="OUTDIR", help="start from the force densities saved in OUTDIR")
        p.add_argument("--record-iterates", action="store_true",
                       help="save every iterate's positions (iterates.npz) for the viewer: formfind render OUTDIR --show")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    parser = _Parser(prog="formfind", description="Compression-only form finding from polygon meshes by perfect "
                     "Laplacians (Herholz et al.). Example: " + EXAMPLES["solve"],
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"formfind {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("demo", help="solve a built-in vault and write results and pictures",
                       description=f"Solve the built-in pavilion vault. Example: {EXAMPLES['demo']}")
    _common(p, units=False)
    p.add_argument("--size", type=vertex_count, default=900, help="target vertex count")

    p = sub.add_parser("structures", help="list the catalogue of benchmark structures",
                       description=f"List the catalogue. Example: {EXAMPLES['structures']}")
    p.add_argument("--json", action="store_true",
                   help="print the catalogue (name, description, tags, default size) as JSON on stdout")

    p = sub.add_parser("perfect", help="perfect Laplacian of a mesh (Algorithm 1)",
                       description=f"Perfect Laplacian (planar or in space). Example: {EXAMPLES['perfect']}")
    p.add_argument("input", help="mesh file (.obj, .off, .ply, .sss, ...) or a catalogue name (its mesh)")
    p.add_argument("--size", type=vertex_count, default=None, help="target vertex count of a catalogue structure")
    p.add_argument("--fixed", "--supports", dest="fixed", default=None, action=_OneRule,
                   help="fixed-vertex rule, the support rules of solve (default boundary-all); --supports is the "
                        "same option under the name the other commands use")
    p.add_argument("--steady", choices=["auto", "start", "off"], default="auto",
                   help="planar meshes: try positive weights with linear precision (the input is then its own "
                        "Tutte embedding) before the first step (auto, start) or never (off)")
    _common(p)

    p = sub.add_parser("solve", help="thrust network of a structure (self-supporting form finding)",
                       description=f"Thrust network under dead load (eq. 12). Example: {EXAMPLES['solve']}")
    p.add_argument("structure", help="catalogue name, spec .toml, .sss file, or a mesh (.obj .off .ply .stl .vtk "
                   ".vtu .vtp, COMPAS .json, Rhino .3dm, .dxf)")
    p.add_argument("--size", type=vertex_count, default=None, help="target vertex count (catalogue structures)")
    p.add_argument("--method", choices=["update", "ipopt"], default="update",
                   help="multiplicative update (main) or the CasADi/IPOPT baseline")
    p.add_argument("--supports", default=None,
                   help="support rule (default: the supports a file marks, else the outer boundary loop)")
    p.add_argument("--thickness", type=float, default=None, help="m (default 0.1 or the spec's)")
    p.add_argument("--unit-weight", type=float, default=None, help="kN/m3 (default 20 or the spec's)")
    p.add_argument("--live-load", type=float, default=None, help="kN/m2 per plan area")
    p.add_argument("--update-loads", action="store_true", help="recompute self-weight from the current geometry")
    p.add_argument("--rise", type=float, default=None, help="target rise (m); required for flat input")
    p.add_argument("--fixed-plan", action="store_true", help="keep the plan exactly (convex QP for the weights)")
    p.add_argument("--steady", choices=["auto", "start", "off"], default=None,
                   help="jump to the steady state solved as a convex program (own interior point): auto (once the "
                        "update is slow or edges vanish), start (before the first step) or off")
    _common(p)

    p = sub.add_parser("dual", help="rebuild the force diagram and Airy lift of a saved result",
                       description=f"Rebuild the force diagram, the Airy lift and their COMPAS documents of a "
                                   f"result folder (updates its result.json). Example: {EXAMPLES['dual']}")
    p.add_argument("outdir", help="a result folder of formfind solve (or of perfect on a planar mesh)")
    p.add_argument("--json", action="store_true", help="print dual_closure_max as JSON on stdout")
    p.add_argument("--quiet", action="store_true", help="nothing on stderr")

    p = sub.add_parser("render", help="render the pictures of a saved result",
                       description=f"Render network_VIEW.png into a result folder (added to its result.json's "
                                   f"files). Example: {EXAMPLES['render']}")
    p.add_argument("outdir", help="a result folder of formfind solve or perfect")
    p.add_argument("--view", choices=["iso", "top", "front"], default="iso", help="camera (default iso)")
    p.add_argument("--show", action="store_true", help="interactive viewer (needs a display)")
    p.add_argument("--json", action="store_true", help="print the picture's path and renderer as JSON on stdout")
    p.add_argument("--quiet", action="store_true", help="nothing on stderr")

    import importlib.util
    for name, (module, help_text, example) in PLUGINS.items():
        if importlib.util.find_spec(module) is None:  # a feature not installed in this build
            continue
        p = sub.add_parser(name, help=help_text, description=f"{help_text}. Example: {example}")
        if name == command:  # import the module (and its dependencies) only when it is the command run
            import importlib
            importlib.import_module(module).add_arguments(p)
    parser.formfind_command = command     # the subcommand run, for the typo hints of its options (_usage_hint)
    return parser


def _say(args, msg):
    if not getattr(args, "quiet", False):
        print(msg, file=sys.stderr)


class _WarningLines:
    """Shows the FormfindWarnings a command raises as one ``warning: ...`` line each on stderr (not Python's
    two-line form with a source line), once each, and remembers them so that a result's own copy of the same
    warning (``result.warnings``, without the file name) is not shown again. Other warnings go to ``fallback``."""

    def __init__(self, quiet: bool, fallback):
        self.quiet, self.fallback, self.shown = quiet, fallback, []

    def __call__(self, message, category, filename, lineno, file=None, line=None):
        if not issubclass(category, FormfindWarning):
            return self.fallback(message, category, filename, lineno, file, line)
        text = " ".join(str(message).split())
        if text not in self.shown:
            self.shown.append(text)
            if not self.quiet:
                sys.stderr.write(f"warning: {text}\n")

    def covers(self, text: str) -> bool:
        return any(text in shown for shown in self.shown)


_WARNING_LINES: _WarningLines | None = None   # the running command's (main sets it)


def _progress(args, total):
    """A tqdm callback on a terminal, silent otherwise."""
    if getattr(args, "quiet", False) or not sys.stderr.isatty():
        return None, None
    from tqdm import tqdm
    bar = tqdm(total=total, unit="it", leave=False, file=sys.stderr)

    def cb(info):
        bar.update(1)
        d = info.get("distance")
        bar.set_postfix_str(f"dist {d:.2e}" if d is not None and d < float("inf") else "")
        return False
    return cb, bar


def _resume_weights(args, mesh, held=None):
    """The force densities ``--resume OUTDIR`` saved, (m,) in ``mesh.edges``' order, or None without it.

    Refused (OptionError naming the folder) where they cannot belong to this run: another edge count, other
    edges (another mesh of the same size), or, given the ``held`` vertices ((s,) indices), no force density on an
    edge this run solves for: the saved run held other vertices (pavilion-vault's weights resumed on cross-vault,
    the same 20 x 20 grid, were refused as "must be > 0 on the active edges ... start from an exact state")."""
    if not getattr(args, "resume", None):
        return None
    import numpy as np
    from .errors import OptionError
    from .output import read_result_folder
    saved = read_result_folder(args.resume)
    w = saved["weights"]
    if w.shape != (mesh.n_edges,):
        raise OptionError(f"--resume {args.resume}: saved weights have {w.shape[0]} edges, the mesh has "
                          f"{mesh.n_edges}; resume with the same input")
    if not np.array_equal(saved["mesh"].edges, mesh.edges):
        raise OptionError(f"--resume {args.resume}: the saved network's edges are not this mesh's (another mesh "
                          f"with as many edges); resume with the same input")
    if held is not None:
        from .errors import FileFormatError
        from .output import read_state
        try:
            held_then = read_state(args.resume, saved["mesh"])["fixed"]
        except FileFormatError:      # no state.npz to tell (damaged, or an older folder): form_find's own check
            held_then = np.zeros(mesh.n_vertices, dtype=bool)
        is_held = np.zeros(mesh.n_vertices, dtype=bool)
        is_held[np.asarray(held, dtype=np.int64)] = True
        # edges between vertices held then (no force density saved) that this run solves for
        lacking = np.flatnonzero(~is_held[mesh.edges].all(axis=1) & held_then[mesh.edges].all(axis=1) & ~(w > 0))
        if lacking.size:
            i, j = (int(v) for v in mesh.edges[lacking[0]])
            raise OptionError(f"--resume {args.resume}: the saved run held other vertices: {lacking.size} edges "
                              f"this run solves for have no force density there (first: edge {int(lacking[0])} "
                              f"({i}, {j})); resume with the vertices the saved run held (--supports, --fixed), "
                              f"or start without --resume")
    return w


def _network_from_args(args):
    """ThrustNetwork and the input path (None for a catalogue name) from the STRUCTURE argument; a mesh file is
    read in m unless --units is given (CONTRACT.md)."""
    from .structures import names_a_mesh_file
    from .thrust import network_from_source
    given = {name: value for name, value in (("thickness", args.thickness), ("unit_weight", args.unit_weight),
                                             ("live_load", args.live_load)) if value is not None}
    is_file = names_a_mesh_file(args.structure)
    net, _ = network_from_source(args.structure, size=args.size, supports=args.supports or None,
                                 units=args.units or ("m" if is_file else None), up=args.up, **given)
    path = Path(args.structure)
    if is_file:
        _warn_given_loads(args, path, net)
    return net, path if path.exists() else None


def _warn_given_loads(args, path, net):
    """A ``.sss`` file's stored loads replace every computed load where it gives them: say so when load options
    were given, which then act at the other vertices only."""
    options = [name for name, value in (("--thickness", args.thickness), ("--unit-weight", args.unit_weight),
                                        ("--live-load", args.live_load)) if value is not None]
    note = net.given_loads_note(options)
    if note:
        warnings.warn(f"{path}: {note}", FormfindWarning, stacklevel=2)


def _warn_marks_not_held(path, mesh, marked, fixed):
    """``formfind perfect`` holds every boundary vertex by default (CONTRACT.md), not the supports a file marks
    (``.sss`` pinned, COMPAS ``is_support``, ``.vtp`` ``fixed``), which ``formfind solve`` holds: say so where the
    two differ at a referenced vertex (an unreferenced one is inert either way), with the fix (``--fixed``)."""
    import numpy as np
    held = np.zeros(mesh.n_vertices, dtype=bool)
    if fixed is not None:
        held[np.asarray(fixed, dtype=np.int64)] = True
    marks = np.zeros(mesh.n_vertices, dtype=bool)
    marks[np.asarray(marked, dtype=np.int64)] = True
    free_marked = np.flatnonzero(marks & ~held & mesh.referenced)
    held_unmarked = np.flatnonzero(held & ~marks & mesh.referenced)
    if not (free_marked.size or held_unmarked.size):
        return
    n_marked = int((marks & mesh.referenced).sum())
    parts = []
    if held_unmarked.size:
        parts.append(f"{held_unmarked.size} unmarked boundary vertices held (first: {int(held_unmarked[0])})")
    if free_marked.size:
        parts.append(f"{free_marked.size} marked vertices left free (first: {int(free_marked[0])})")
    indices = ",".join(str(int(i)) for i in np.flatnonzero(marks & mesh.referenced)[:3])
    warnings.warn(f"{path}: the file marks {n_marked} vertices as supports (formfind solve holds them), while "
                  f"perfect holds every boundary vertex by default (CONTRACT.md): {' and '.join(parts)}; to hold "
                  f"the file's supports instead give --fixed with their indices ({indices},...) or --fixed file:PATH "
                  f"(one index a line)", FormfindWarning, stacklevel=2)


def _keep_command_warnings(result):
    """The FormfindWarnings the command raised outside the solver (reading the input: a declared unit overridden,
    a .sss file's loads replacing the load options, ...) join ``result.warnings`` ahead of the solver's own, so
    that result.json and report.html keep them as stderr showed them. A solver warning shown with the file's
    name (``path: 2 unreferenced vertices ...``) is its result copy, not added twice."""
    if _WARNING_LINES is None:
        return
    own = [" ".join(str(w).split()) for w in result.warnings]
    result.warnings[:0] = [shown for shown in _WARNING_LINES.shown if not any(text in shown for text in own)]


#: The end of a solve / perfect summary line without -o: a designer who left it out was told nothing of it.
NOTHING_WRITTEN = "; nothing written (-o OUTDIR writes the result folder)"


def _finish(args, result, outdir, input_path):
    from .output import write_result_folder
    # the unit the input was read in (a catalogue structure or spec is generated in metres), CONTRACT.md
    result.extra.setdefault("input_units", getattr(args, "units", None) or "m")
    result.extra.setdefault("input_up", getattr(args, "up", None) or "z")     # the file's up axis (--up)
    command = "formfind " + " ".join(shlex.quote(a) for a in getattr(args, "argv", sys.argv[1:]))
    _keep_command_warnings(result)
    summary = result.summary()
    if outdir:
        summary = write_result_folder(result, outdir, command=command, input_path=input_path,
                                      pictures=not getattr(args, "no_pictures", False),
                                      diagrams=getattr(args, "diagrams", "auto"))
    if args.json:
        from .output import json_text
        sys.stdout.write(json_text(summary, indent=None))
    else:
        _say(args, f"{summary['kind']} [{summary['method']}]: {summary['status']} in {summary['iterations']} "
                   f"iterations, {summary['time_s']:.2f} s; residual_max_rel {summary['residual_max_rel']:.2e}, "
                   f"deviation_max {summary['deviation_max']:.3g} of the diagonal"
                   + (f" ({summary['deviation_max'] * summary['bbox_diagonal']:.3g} m)" if "bbox_diagonal" in summary
                      else "") + (f" -> {outdir}" if outdir else NOTHING_WRITTEN))
        for w in summary.get("warnings", []):
            if _WARNING_LINES is None or not _WARNING_LINES.covers(" ".join(str(w).split())):
                _say(args, f"warning: {w}")
        if not result.converged:
            _say(args, f"not converged: {summary['message']}")
    return 0 if result.converged else 1


def _refuse_options_the_run_ignores(args):
    """Options of ``solve`` the chosen run would ignore, refused (not dropped without a word): the update's
    acceleration, steady-state jump and recorded iterates with ``--method ipopt`` (the baseline is its own solver,
    and its iterates are not exact pairs to record) and, with the resumed weights, with ``--fixed-plan`` (a convex
    QP for the weights, solved once); ``--steady start|auto`` with ``--accel none`` (the plain update of eq. 8
    alone: the jump belongs to the accelerated runs)."""
    from .errors import OptionError
    from .options import unused_options_error
    update_only = [name for name, value in (("--accel", args.accel), ("--steady", getattr(args, "steady", None)),
                                            ("--record-iterates", args.record_iterates or None)) if value is not None]
    if args.method == "ipopt":
        if update_only:
            raise unused_options_error(update_only, "of the multiplicative update, not of --method ipopt (the IPOPT "
                                                    "baseline has no acceleration or steady-state jump, and its "
                                                    "iterates are not exact (x, w) pairs)", "use --method update")
        return
    given = update_only + (["--resume"] if getattr(args, "resume", None) is not None else [])
    if args.fixed_plan and given:
        raise unused_options_error(given, "of the multiplicative update, which --fixed-plan does not run (it solves "
                                          "a convex QP for the weights once)", "drop --fixed-plan")
    if args.accel == "none" and getattr(args, "steady", None) in ("start", "auto"):
        raise OptionError(f"--steady {args.steady}: the steady-state jump belongs to the accelerated update, and "
                          f"--accel none runs the plain update (eq. 8) alone: drop --steady, or choose --accel "
                          f"auto, newton or anderson")


def cmd_solve(args, default_out=None):
    from .thrust import form_find
    _refuse_options_the_run_ignores(args)
    net, input_path = _network_from_args(args)
    outdir = args.out or default_out
    w0 = _resume_weights(args, net.mesh, net.supports)
    cb, bar = _progress(args, args.max_iters)
    try:
        result = form_find(net, method=args.method, accel=args.accel or "auto", tol=args.tol,
                           max_iters=args.max_iters, backend=args.backend, time_limit=args.time_limit,
                           update_loads=args.update_loads,
                           rise=args.rise, fixed_plan=args.fixed_plan, callback=cb, w0=w0,
                           record_iterates=args.record_iterates, steady=getattr(args, "steady", None) or "auto")
    finally:
        if bar is not None:
            bar.close()
    return _finish(args, result, outdir, input_path)


def cmd_demo(args):
    args.structure = "pavilion-vault"
    for name, val in (("method", "update"), ("supports", None), ("thickness", None), ("unit_weight", None),
                      ("live_load", None), ("update_loads", False), ("rise", None), ("fixed_plan", False),
                      ("units", None), ("up", None)):
        setattr(args, name, val)
    return cmd_solve(args, default_out="out/demo")


def cmd_structures(args):
    from .structures import list_structures
    infos = list_structures()
    if args.json:
        print(json.dumps([{"name": i.name, "description": i.description, "tags": list(i.tags),
                           "default_size": i.size} for i in infos]))
    else:
        for i in infos:
            print(f"{i.name:24s} {i.size:6d}  {i.description}")
    return 0


def cmd_perfect(args):
    import numpy as np
    from .perfect import perfect_laplacian
    from .supports import resolve_supports
    from .structures import input_mesh_and_marks
    mesh, marked = input_mesh_and_marks(args.input, size=args.size, units=args.units, up=args.up)
    if args.steady == "start":
        # the linear-precision jump is tried on planar meshes under the accelerated update only: asked for
        # elsewhere it was dropped without a word
        from .errors import OptionError
        from .perfect import is_planar
        if args.accel == "none":
            raise OptionError("--steady start: the linear-precision jump belongs to the accelerated update, and "
                              "--accel none runs the plain update (eq. 8) alone: drop --steady, or choose --accel "
                              "auto, newton or anderson")
        if not is_planar(mesh.vertices[mesh.referenced]):
            raise OptionError(f"--steady start: the linear-precision jump is for planar meshes (Algorithm 1, zero "
                              f"right-hand side), and {args.input} is in space (eq. 9-10): drop --steady")
    fixed = resolve_supports(mesh, args.fixed or "boundary-all") if args.fixed or mesh.boundary_loops else None
    if marked is not None and not args.fixed and not mesh.boundary_loops:
        # a closed mesh has no boundary to hold (CONTRACT.md's default): the supports the file marks, which it
        # asked --fixed for, are held instead
        fixed = np.asarray(marked, dtype=np.int64)
        warnings.warn(f"{args.input}: the mesh is closed, with no boundary to hold (perfect's default, "
                      f"CONTRACT.md): perfect holds the {fixed.size} vertices the file marks as supports; --fixed "
                      f"chooses others", FormfindWarning, stacklevel=2)
    elif marked is not None and not args.fixed:
        _warn_marks_not_held(args.input, mesh, marked, fixed)
    w0 = _resume_weights(args, mesh, fixed)
    cb, bar = _progress(args, args.max_iters)
    try:
        result = perfect_laplacian(mesh, fixed=fixed, w0=w0, tol=args.tol, max_iters=args.max_iters,
                                   accel=args.accel or "auto", backend=args.backend, time_limit=args.time_limit,
                                   callback=cb, record_iterates=args.record_iterates, steady=args.steady)
    finally:
        if bar is not None:
            bar.close()
    return _finish(args, result, args.out, args.input)


def cmd_dual(args):
    import numpy as np
    from .dual import write_diagrams
    from .output import LEAN_DIAGRAMS_WARNING, read_result_folder, read_state, rewrite_result_json
    saved = read_result_folder(args.outdir)
    if saved["result"].get("kind") == "perfect" and not saved["result"].get("planar", False):
        from .errors import OptionError
        raise OptionError(f"{args.outdir} holds a perfect Laplacian of a mesh in space: its L x is the input's "
                          f"integrated mean-curvature normal (eq. 9-10), not zero, so its plan is not in equilibrium "
                          f"and has no force diagram; "
                          f"give a thrust result or a planar perfect Laplacian")
    state = read_state(args.outdir, saved["mesh"])
    # the vertex loads the run balanced (kN), for the COMPAS form diagram's pz and reactions: rebuilt without them
    # it said pz = 0 at every vertex. Folders written before state.npz kept them: the loads network.vtp carries
    loads = state["loads"] if "loads" in state else _saved_vertex_loads(args.outdir, saved)
    compas = loads is not None or saved["result"].get("kind") != "thrust"    # a perfect Laplacian has no loads
    closure = write_diagrams(args.outdir, saved["mesh"], state["vertices"], state["weights"], state["fixed"],
                             compas=compas, loads=loads)
    # the run's warning that the SVG and the COMPAS documents were left out (--diagrams auto, a large network)
    # no longer holds once they are written
    kept_warnings = [w for w in saved["result"].get("warnings", [])
                     if not (compas and str(w).startswith(LEAN_DIAGRAMS_WARNING))]
    rewrite_result_json(args.outdir, saved["result"], dual_closure_max=float(closure), warnings=kept_warnings)
    if args.json:
        print(json.dumps({"dual_closure_max": float(closure)}))
    elif not args.quiet:
        kept = "" if compas else " (the COMPAS documents left as they were: this folder keeps no vertex loads)"
        print(f"force diagram and Airy lift rebuilt in {args.outdir}; dual_closure_max {closure:.2e}{kept}",
              file=sys.stderr)
    return 0


def _saved_vertex_loads(outdir, saved):
    """(n,) kN, the ``load`` point data of a result folder's network.vtp, or None (no file, no pyvista, no such
    array, or not one value per vertex)."""
    import numpy as np
    path = Path(outdir) / "network.vtp"
    if not path.is_file():
        return None
    try:
        import pyvista as pv
        loads = pv.read(str(path)).point_data.get("load")
    except Exception:        # an optional source: without it the COMPAS documents are left as they are
        return None
    if loads is None or len(loads) != saved["mesh"].n_vertices:
        return None
    return np.asarray(loads, dtype=np.float64)


def cmd_render(args):
    import numpy as np
    from . import viz
    from .metrics import axial_forces
    from .output import read_iterates, read_result_folder, read_state, rewrite_result_json
    saved = read_result_folder(args.outdir)
    mesh = saved["mesh"]
    state = read_state(args.outdir, mesh)
    x, w, fixed = state["vertices"], state["weights"], state["fixed"]
    f = axial_forces(x, w, mesh.edges)["force"]
    supports = np.flatnonzero(fixed & mesh.referenced)
    if args.show:
        iterates = read_iterates(args.outdir, mesh)
        iterates = [mesh.vertices, x] if iterates is None else list(iterates)
        viz.show_iterations(mesh, iterates)   # a slider from the input to the result
        return 0
    out = Path(args.outdir) / f"network_{args.view}.png"
    r = viz.render_network(out, mesh, x, f, supports, view=args.view)
    rewrite_result_json(args.outdir, saved["result"])     # the new picture joins the manifest and the report
    if args.json:
        print(json.dumps({"picture": str(r.path), "backend": r.backend}))
    elif not args.quiet:
        print(f"wrote {r.path} ({r.backend})", file=sys.stderr)
    return 0


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(command)
    args = parser.parse_args(argv)
    args.argv = argv
    if args.command is None:
        parser.print_help()
        return 2
    handlers = {"demo": cmd_demo, "solve": cmd_solve, "structures": cmd_structures, "perfect": cmd_perfect,
                "dual": cmd_dual, "render": cmd_render}
    if args.command in PLUGINS:
        import importlib
        handler = importlib.import_module(PLUGINS[args.command][0]).main
    else:
        handler = handlers[args.command]
    return run_command(handler, args, replaces=args.command != "sweep")


def run_command(handler, args, prog: str = "formfind", replaces: bool = True) -> int:
    """Run one parsed subcommand, ``handler(args) -> exit code``, under the command line's contract
    (CONTRACT.md): an output folder ``args.out`` that cannot be made, or is a folder formfind did not write, is
    refused before the run (``replaces``: the result replaces the folder whole, as every command but ``sweep``
    does); FormfindWarnings are shown as one ``warning:`` line each; bad input (FormfindInputError), a missing
    file, a failed write (OSError) and an exhausted memory are one ``{prog}: error: ...`` line on stderr and exit
    2; a numerical breakdown is exit 1; Ctrl-C is exit 130. ``formfind COMMAND`` and every ``python -m
    formfind.COMMAND`` run through it, so both give the same messages and codes.
    """
    global _WARNING_LINES
    try:
        if getattr(args, "out", None):      # every -o/--out is an output folder: refuse one that cannot be made
            check_output_dir(args.out, replaces=replaces)   # before the run, not after it
        with warnings.catch_warnings():
            _WARNING_LINES = warnings.showwarning = _WarningLines(getattr(args, "quiet", False), warnings.showwarning)
            try:
                return int(handler(args))
            finally:
                _WARNING_LINES = None
    except FormfindInputError as exc:
        msg = " ".join(str(exc).split())
        sys.stderr.write(f"{prog}: error: {msg}\n")
        return 2
    except FileNotFoundError as exc:
        sys.stderr.write(f"{prog}: error: {exc.filename or exc}: no such file; check the path\n")
        return 2
    except NumericalBreakdown as exc:
        sys.stderr.write(f"{prog}: numerical breakdown: {exc}\n")
        return 1
    except OSError as exc:   # a full disk, a read-only file system, ...: one line, not a traceback (and, as the
        # folders are written atomically, nothing half-written: the previous result or none)
        where = f"{exc.filename}: " if exc.filename else ""
        sys.stderr.write(f"{prog}: error: {where}{exc.strerror or exc}; check the path, its permissions and the "
                         f"free disk space (nothing half-written was left)\n")
        return 2
    except MemoryError as exc:   # e.g. --size 1e12: numpy's "Unable to allocate 7.28 TiB", not a traceback
        # CONTRACT.md: exit 1 promises a saved state, which there is not; the fix is the input's (exit 2)
        detail = " ".join(str(exc).split()) or "an allocation failed"
        sys.stderr.write(f"{prog}: error: out of memory: {detail}; the input is too large for this machine's "
                         f"memory: give a smaller --size or a coarser mesh\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"{prog}: interrupted\n")
        return 130


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
