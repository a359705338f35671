"""``formfind compare``: the same structures through several methods, with the same metrics, side by side.

For every structure and size the harness runs each requested method and writes one row per
(structure, size, method, start). A structure is a catalogue name, a spec ``.toml`` or a mesh file
(:meth:`formfind.thrust.ThrustNetwork.from_file`: the supports the file marks, else outer, and the default load
case with the file's stored loads; run once at its own vertex count, ``size_requested`` None). ``supports``,
``thickness``, ``unit_weight``, ``live_load`` (and ``units`` for mesh files) replace those of every structure
(:func:`variant_network`), checked on each structure before the first run:

* ``update``: the multiplicative update (:func:`formfind.thrust.form_find`, Anderson-accelerated, eq. 8/12);
* ``ipopt`` with ``start = "input"`` (**cold**): the CasADi/IPOPT nonlinear program of
  :func:`formfind.baseline.ipopt_form_find` started from the input geometry and least-squares force densities;
* ``ipopt`` with ``start = "warm"``: the same program started from the update's result (``x0``, ``w0``), so its
  objective (the squared deviation from the input) can only improve on the update's if the update's network is
  not already a local minimum; the ratio ``rms_ratio_to_update`` (IPOPT RMS deviation / update RMS deviation)
  says how close the update gets to that optimum;
* ``tna``: compas_tna's horizontal then vertical equilibrium (:func:`formfind.tna.tna_form_find`, an optional
  extra), at the update's rise when the update ran, else the input's.

Every figure of a row (``residual_max_rel``, deviations, forces, tension edges) is computed by
:mod:`formfind.metrics` from the returned ``(x, w)`` pair, whichever method produced it.

Isolation and time limits: every (structure, size, method, start) runs in its own Python process
(``python -m formfind.compare --run-case ...``). The method gets ``time_limit`` itself (the update's and IPOPT's
own wall-time limits); the process is killed after ``time_limit + max(30 s, time_limit / 2)`` (imports, mesh
generation, IPOPT's symbolic set-up and the polish), so a hung solver cannot hang the harness: such a variant
gets a row with ``status = "killed"`` and ``timed_out = true``. The update's state goes to the warm-started IPOPT
through an ``.npz`` file in a temporary folder.

Reproducibility: the catalogue structures are generated deterministically (their noise seeds are recorded per
row), no other randomness is used, and ``comparison.json`` records the versions of numpy, scipy, casadi, IPOPT
(the library bundled with casadi), compas_tna, formfind and Python, the machine, the options and the exact
command.

Output (written into a temporary sibling folder and renamed into place): ``comparison.csv``,
``comparison.md``, ``comparison.json``, ``comparison.png`` (RMS deviation against wall time, one marker per row,
with the update's deviation trajectory) and ``convergence.png`` (:func:`formfind.viz.plot_convergence`: the
update's residual and change per iteration, IPOPT's primal infeasibility ``inf_pr`` per iteration).

Fairness of the timing: each variant's process first runs its method once on a 25-vertex vault (imports, CasADi's
code generation paths, first-call set-up), then times the real run; ``time_s`` is the method's own wall time
(the update: the whole ``form_find``; IPOPT: set-up, least-squares start, IPOPT and the polish; compas_tna:
building the diagrams and both equilibria). IPOPT gets exact sparse derivatives and the tolerance of
``form_find(method="ipopt")``.

Exit codes (CONTRACT.md): 0 when every row was written (a failed, timed-out or skipped variant is a row), 2 for
bad usage, 130 when interrupted.

Examples
--------
>>> from formfind.compare import compare                            # doctest: +SKIP
>>> out = compare(["pavilion-vault", "dome-tri"], sizes=[150], outdir="cmp", time_limit=60)  # doctest: +SKIP
>>> [(r["structure"], r["method"], r["start"], r["converged"]) for r in out["rows"]]        # doctest: +SKIP
"""
from __future__ import annotations

import argparse
import csv
import datetime as _dt
import io as _io
import json
import math
import numbers
import os
import platform
import re
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .errors import OptionError
from .metrics import RESIDUAL_TARGET
from .options import (LENGTH_UNITS, UP_AXES, add_mesh_file_arguments, did_you_mean, flag, parse_sizes,
                      positive_number, unused_options_error, whole_number)

__all__ = ["compare", "add_arguments", "main", "run_variant", "METHODS", "CSV_FIELDS", "variants"]

SCHEMA_VERSION = 1
METHODS = ("update", "ipopt", "tna")
NEGATIVE_WEIGHT_TOL = 1e-12
HISTORY_POINTS = 400
"""At most this many points of each per-iteration history are kept in comparison.json."""

CSV_FIELDS = (
    "structure", "size_requested", "n_vertices", "n_edges", "n_free", "method", "start", "backend", "status",
    "converged", "timed_out", "time_s", "iterations", "residual_max_rel", "min_force_density", "min_force", "max_force",
    "n_tension_edges", "deviation_max", "deviation_rms", "height_deviation_max", "plan_deviation_max", "rise",
    "rms_ratio_to_update", "time_ratio_to_update", "objective", "solver_time_s", "message",
)


# ================================================================================================ variants
def variants(methods, warm_start: bool = True) -> list[tuple[str, str]]:
    """The (method, start) pairs run per case, in order: the update first (the warm start needs its result).

    ``ipopt`` gives ``("ipopt", "input")`` (cold) and, with ``warm_start``, ``("ipopt", "warm")``; a warm start
    runs the update even when ``update`` is not among ``methods`` (its row is written too).
    """
    methods = list(methods)
    out = []
    if "update" in methods or ("ipopt" in methods and warm_start):
        out.append(("update", "input"))
    if "ipopt" in methods:
        out.append(("ipopt", "input"))
        if warm_start:
            out.append(("ipopt", "warm"))
    if "tna" in methods:
        out.append(("tna", "input"))
    return out


def _hard_timeout(time_limit):
    if time_limit is None:
        return None
    return float(time_limit) + max(30.0, 0.5 * float(time_limit))


# ================================================================================================ one variant
def _thin(values, k: int = HISTORY_POINTS) -> list:
    import numpy as np
    a = np.asarray(values, dtype=np.float64).ravel()
    if a.size > k:
        idx = np.unique(np.linspace(0, a.size - 1, k).round().astype(np.int64))
        a = a[idx]
    return [float(v) if math.isfinite(v) else None for v in a]


def _ff(v):
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _result_row(result, network) -> dict:
    """The metric columns of a row, all from :mod:`formfind.metrics` through the result's properties."""
    import numpy as np
    from . import metrics
    mesh = network.mesh
    act = result.active
    w_act = result.weights[act]
    dev = metrics.deviations(result.vertices, mesh.vertices, mesh.bbox_diagonal)
    forces = metrics.axial_forces(result.vertices, result.weights, mesh.edges)["force"][act]
    n_tension = int((w_act < -NEGATIVE_WEIGHT_TOL).sum())
    n_tension = max(n_tension, int(result.extra.get("n_tension_edges", 0)))
    res = metrics.residual_max_rel(result.vertices, result.weights, mesh.edges, result.free, result.target)
    return {
        "status": result.status, "converged": bool(result.converged), "time_s": float(result.time_s),
        "iterations": int(result.iterations), "residual_max_rel": _ff(res),
        "min_force_density": _ff(w_act.min()) if w_act.size else None,
        "min_force": _ff(forces.min()) if forces.size else None,
        "max_force": _ff(forces.max()) if forces.size else None,
        "n_tension_edges": n_tension, **{k: _ff(v) for k, v in dev.items()},
        "rise": _ff(result.rise), "message": result.message,
        "n_vanishing_edges": int(len(result.vanishing_edges)),
        "all_finite": bool(np.isfinite(result.vertices).all() and np.isfinite(result.weights).all()),
    }


def _ipopt_result(network, out, start, t0):
    """Wrap a :class:`formfind.baseline.BaselineOutcome` into a ThrustResult (as ``form_find(method="ipopt")``)."""
    import numpy as np
    from .results import ThrustResult
    mesh = network.mesh
    held = network.support_mask | ~mesh.referenced
    loads = network.vertex_loads()
    target = np.zeros((mesh.n_vertices, 3))
    target[:, 2] = -loads
    target[held] = 0.0
    hist = (out.ipopt_stats or {}).get("history", {})
    history = {"inf_pr": np.asarray(hist.get("inf_pr", []), dtype=np.float64),
               "residual": np.array([out.residual_max_rel])}
    from .baseline import contract_status
    status = contract_status(out)
    return ThrustResult(kind="thrust", method="ipopt", mesh=mesh, vertices=out.vertices, weights=out.weights,
                        fixed=held, target=target, converged=bool(out.converged), status=status,
                        message=out.message, iterations=int(out.iterations), time_s=time.perf_counter() - t0,
                        history=history, evaluations=int(out.iterations), options={"start": start},
                        extra={"ipopt_status": out.status, "solver_time_s": float(out.solver_time_s),
                               "objective": float(out.objective), "polished": bool(out.polished)},
                        loads=loads, supports=network.supports)


def _warm_up(method: str, backend: str = "auto") -> float:
    """Run ``method`` once on a 5 x 5 pavilion vault so imports and first-call set-up stay out of the timing."""
    from .structures import load_structure
    from .thrust import ThrustNetwork, form_find
    t0 = time.perf_counter()
    net = ThrustNetwork.from_structure(load_structure("pavilion-vault", size=25))
    try:
        if method == "update":
            form_find(net, backend=backend)
        elif method == "ipopt":
            from .baseline import ipopt_form_find
            ipopt_form_find(net.mesh, net.mesh.vertices, net.support_mask, net.vertex_loads())
        elif method == "tna":
            from .tna import tna_available, tna_form_find
            if tna_available():
                tna_form_find(net, kmax=2)
    except Exception:  # the warm-up only warms; the timed run reports any problem
        pass
    return time.perf_counter() - t0


LOAD_FIELDS = ("thickness", "unit_weight", "live_load")   # the load options a comparison may set for every structure


def variant_network(spec: dict):
    """``(ThrustNetwork, size_requested, seeds)`` of a variant's structure, as every method of it sees it.

    ``spec`` keys: ``structure`` (catalogue name, spec ``.toml`` or mesh file), ``size``, and the comparison's
    options for every structure: ``supports`` (a rule of :mod:`formfind.supports`, None: the structure's own, a
    mesh file's marked supports else outer), ``units`` (a mesh file's length unit, None: the unit it declares,
    else m), ``up`` (a mesh file's up axis, None: z) and ``loads`` (a dict of :data:`LOAD_FIELDS`: thickness m,
    unit_weight kN/m³, live_load kN/m²; missing fields: the structure's own, for a mesh file 0.1 m x 20 kN/m³ and
    no live load). A mesh file is used as it is (``size`` ignored, ``size_requested`` None, no seeds)."""
    from .structures import names_a_mesh_file
    from .thrust import network_from_source
    is_file = names_a_mesh_file(spec["structure"])
    net, st = network_from_source(spec["structure"], size=None if is_file else spec.get("size"),
                                  supports=spec.get("supports"), units=spec.get("units") if is_file else None,
                                  up=spec.get("up") if is_file else None,
                                  **dict(spec.get("loads") or {}))
    if st is None:
        return net, None, {}
    seeds = {k: v.get("seed") for k, v in st.spec.items() if isinstance(v, dict) and "seed" in v}
    return net, int(st.size_requested), seeds


def run_variant(spec: dict) -> dict:
    """Run one (structure, size, method, start) in this process and return its row.

    ``spec`` keys: ``structure``, ``size`` (or None for the spec's default), ``method``, ``start``,
    ``time_limit`` (s or None), ``tol``, ``max_iters``, ``tna`` (options of :func:`formfind.tna.tna_form_find`),
    ``state_out`` (where the update saves its ``(x, w)`` pair, ``.npz``), ``state_in`` (the update's state for a
    warm start and for the tna rise), ``warm_up`` (default True: run the method once on a 25-vertex vault first, so
    that imports and first-call costs are not timed), and ``supports``, ``units``, ``loads`` as for
    :func:`variant_network`.
    """
    import numpy as np
    from .thrust import form_find

    method, start = spec["method"], spec["start"]
    row = {"structure": spec["structure"], "size_requested": spec.get("size"), "method": method, "start": start,
           "timed_out": False}
    net, size_requested, seeds = variant_network(spec)
    mesh = net.mesh
    held = net.support_mask | ~mesh.referenced
    row.update({"n_vertices": int(mesh.n_vertices), "n_edges": int(mesh.n_edges), "n_faces": int(mesh.n_faces),
                "n_free": int((~held).sum()), "size_requested": size_requested, "seeds": seeds})
    tl = spec.get("time_limit")
    if spec.get("warm_up", True):
        row["warm_up_s"] = _warm_up(method, spec.get("backend", "auto"))
    state_in = spec.get("state_in")
    prior = None
    if state_in and Path(state_in).is_file():
        with np.load(state_in) as z:
            prior = {"vertices": z["vertices"], "weights": z["weights"], "rise": float(z["rise"])}
    history = {}
    t0 = time.perf_counter()
    if method == "update":
        result = form_find(net, tol=spec.get("tol", 1e-6), max_iters=spec.get("max_iters", 5000), time_limit=tl,
                           backend=spec.get("backend", "auto"))
        row["backend"] = result.extra.get("backend")
        if spec.get("state_out"):
            np.savez(spec["state_out"], vertices=result.vertices, weights=result.weights, rise=result.rise)
        for key in ("residual", "change", "distance", "deviation", "time"):
            if key in result.history:
                history[key] = _thin(result.history[key])
        row["timed_out"] = result.status == "time_limit"
    elif method == "ipopt":
        from .baseline import ipopt_form_find
        kwargs = {}
        if start == "warm":
            if prior is None:
                row.update({"status": "skipped", "converged": False,
                            "message": "no update result to start from (the update did not finish)"})
                return row
            kwargs = {"x0": prior["vertices"], "w0": prior["weights"]}
        out = ipopt_form_find(mesh, mesh.vertices, held, net.vertex_loads(), mode="all",
                              tol=min(float(spec.get("tol", 1e-6)), 1e-9), time_limit=tl, **kwargs)
        result = _ipopt_result(net, out, start, t0)
        row["timed_out"] = out.status in ("Maximum_WallTime_Exceeded", "Maximum_CpuTime_Exceeded")
        row["objective"] = float(out.objective)
        row["solver_time_s"] = float(out.solver_time_s)
        row["ipopt_status"] = out.status
        history["inf_pr"] = _thin((out.ipopt_stats or {}).get("history", {}).get("inf_pr", []))
    elif method == "tna":
        from .tna import tna_available, tna_form_find
        if not tna_available():
            from .tna import _INSTALL_HINT
            row.update({"status": "skipped", "converged": False, "message": _INSTALL_HINT})
            return row
        if mesh.n_faces == 0:
            row.update({"status": "skipped", "converged": False,
                        "message": "compas_tna needs a form diagram with faces; this structure has only edges"})
            return row
        opts = dict(spec.get("tna") or {})
        if opts.get("rise") is None and prior is not None:
            opts["rise"] = prior["rise"]
        result = tna_form_find(net, **opts)
        row["tna"] = {k: result.extra[k] for k in ("max_angle_deviation_deg", "zmax", "zmax_reached", "scale",
                                                   "tna_version", "timings") if k in result.extra}
        row["tna"]["options"] = result.options
    else:
        raise OptionError(f"unknown method {method!r}{did_you_mean(method, METHODS)}; choose from "
                          f"{', '.join(METHODS)}")
    row.update(_result_row(result, net))
    row["time_s"] = float(result.time_s)
    if method == "update":
        row["objective"] = float(np.sum((result.vertices - mesh.vertices)[~held] ** 2))
    elif method == "tna":
        row["objective"] = float(np.sum((result.vertices - mesh.vertices)[~held] ** 2))
    row["history"] = history
    return row


# ================================================================================================ orchestration
def _case_env() -> dict:
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parent.parent)
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def _run_isolated(spec: dict, hard_timeout, env) -> dict:
    """Run ``spec`` in a fresh process; a killed or crashed process still gives an honest row."""
    base = {"structure": spec["structure"], "size_requested": spec.get("size"), "method": spec["method"],
            "start": spec["start"], "converged": False}
    with tempfile.TemporaryDirectory(prefix="formfind-compare-case-") as tmp:
        out = Path(tmp) / "row.json"
        cmd = [sys.executable, "-m", "formfind.compare", "--run-case", json.dumps(spec), "--case-out", str(out)]
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=hard_timeout)
        except subprocess.TimeoutExpired:
            wall = time.perf_counter() - t0
            tl = spec.get("time_limit")
            return {**base, "status": "killed", "timed_out": True, "time_s": wall, "case_wall_s": wall,
                    "message": f"the case process was killed after {wall:.1f} s (time limit {tl:g} s plus "
                               f"{hard_timeout - float(tl):.0f} s for set-up): the method did not return in time"}
        wall = time.perf_counter() - t0
        if out.is_file():
            row = json.loads(out.read_text())
        else:
            tail = " | ".join((proc.stderr or "").strip().splitlines()[-3:])
            row = {**base, "status": "error", "timed_out": False, "time_s": wall,
                   "message": f"the case process exited with code {proc.returncode}: {tail}"}
        row["case_wall_s"] = wall
        return row


def _ipopt_version() -> str | None:
    """IPOPT's version from the library casadi bundles (``libipopt.so.X.Y.Z``), without running it."""
    import importlib.util
    spec = importlib.util.find_spec("casadi")
    if spec is None or not spec.submodule_search_locations:
        return None
    best = None
    for loc in spec.submodule_search_locations:
        for p in Path(loc).glob("*ipopt*"):
            m = re.search(r"ipopt[^0-9]*?(\d+\.\d+\.\d+)", p.name)
            if m and not p.name.startswith("libsipopt") and "nlpsol" not in p.name:
                best = m.group(1)
    return best


def _versions() -> dict:
    from importlib import metadata
    out = {}
    for dist in ("formfind", "numpy", "scipy", "casadi", "compas_tna", "compas", "matplotlib"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = None
    out["ipopt"] = _ipopt_version()
    out["python"] = platform.python_version()
    return out


def _machine() -> dict:
    try:
        load = list(os.getloadavg())
    except OSError:
        load = None
    return {"date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "platform": platform.platform(), "machine": platform.machine(), "nproc": os.cpu_count(),
            "load_average_start": load}


def _check_structures(structures) -> list[str]:
    """Catalogue names, spec ``.toml`` files and mesh files (any format :func:`formfind.formats.read_mesh_file`
    reads, or ``.sss``), each once (:func:`_check_network_options` then reads the mesh files)."""
    from .structures import list_structures
    if isinstance(structures, (str, os.PathLike)):     # one structure: compare("arch") iterated 'a', 'r', ...
        structures = [structures]
    try:
        names = list(dict.fromkeys(str(s) for s in structures))     # each once, in the order given
    except TypeError:
        raise OptionError(f"structures must be a list of catalogue names, .toml specs or mesh files, not "
                          f"{type(structures).__name__}") from None
    if not names:
        raise OptionError("give at least one structure (a catalogue name such as pavilion-vault, a .toml spec or "
                          "a mesh file)")
    known = {i.name for i in list_structures()}
    bad = [s for s in names if s not in known and not Path(s).is_file()]
    paths = [s for s in bad if Path(s).suffix or "/" in s or os.sep in s]
    if paths:   # a file name, not a mistyped catalogue name: say so, as solve does
        what = "is a directory, not a mesh file or spec" if Path(paths[0]).is_dir() else "no such file"
        raise OptionError(f"{paths[0]}: {what}; check the path (a mesh file or a .toml spec), or give a catalogue "
                          f"name such as pavilion-vault")
    parts = [p.strip() for p in bad[0].split(",")] if bad else []
    if len(parts) > 1 and all(p in known or Path(p).is_file() for p in parts):
        # --sizes and --methods take comma lists, the structures do not (a file name may hold a comma)
        raise OptionError(f"unknown structure {bad[0]!r}: give the structures as separate arguments, not a comma "
                          f"list (formfind compare {' '.join(parts)}; a list in Python)")
    if bad:
        raise OptionError(f"unknown structure {bad[0]!r}{did_you_mean(bad[0], known)}; choose catalogue names from "
                          f"{', '.join(sorted(known))} or give the path of a .toml spec or of a mesh file")
    return names


def _check_network_options(names, sizes, supports, units, loads, up=None) -> list[str]:
    """Refuse a bad mesh file, ``supports``, ``units`` or ``loads`` (the options every structure gets) before the
    first run, where every variant would fail on them: each mesh file is read and built with them (a file that
    cannot be read names the file and line), and with such options each catalogue structure too, once per size
    (a support rule that selects no vertex, or an index file of another vertex count, names the rule; a negative
    thickness names the field). Returns the warnings (also raised as FormfindWarning, each once): those of
    reading and building the inputs (unreferenced vertices, a unit other than the file declares, a plan too large
    for its unit, ...) and a mesh file whose stored loads replace the load options at its vertices."""
    import warnings

    from .errors import FormfindWarning
    from .structures import names_a_mesh_file
    files = [n for n in names if names_a_mesh_file(n)]
    _refuse_file_options_without_files(bool(files), {"up": up, "units": units}, cli=False)
    bad = sorted(set(loads) - set(LOAD_FIELDS))
    if bad:
        raise OptionError(f"unknown load option {bad[0]!r}; use {', '.join(LOAD_FIELDS)}")
    check_all = supports is not None or bool(loads)
    if not check_all:       # a spec file is built once per size: a bad spec (a field, a generator parameter, a
        from .structures import list_structures, load_structure    # sweep spec) was an error row per variant,
        catalogue = {info.name for info in list_structures()}      # with exit 0
        for name in names:
            if name not in files and name not in catalogue:
                for size in (sizes or [None]):
                    load_structure(name, size=size)
    notes = []
    for name in (names if check_all else files):
        for size in (sizes if sizes and name not in files else [None]):
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                net, _, _ = variant_network({"structure": name, "size": size, "supports": supports,
                                             "units": units, "loads": loads, "up": up})
            for w in caught:          # reading the input: unreferenced vertices, units, faces re-oriented, ...
                if issubclass(w.category, FormfindWarning):
                    text = str(w.message)
                    notes.append(text if text.startswith(name) else f"{name}: {text}")
                else:
                    warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
            net.checked_loads()       # LoadError naming the field: negative, non-finite, or no load at all
            note = net.given_loads_note(sorted(loads)) if name in files else None
            if note:
                notes.append(f"{name}: {note}")
    notes = list(dict.fromkeys(notes))
    for note in notes:
        warnings.warn(note, FormfindWarning, stacklevel=3)
    return notes


def _refuse_file_options_without_files(any_file: bool, options: dict, cli: bool) -> None:
    """OptionError for a mesh-file option (``units``, ``up``) given where no structure compared is a mesh file,
    named as the command line (``cli``: ``--units mm``) or Python (``units='mm'``) spells it."""
    meaning = {"units": ("the unit of a mesh file's lengths", "in metres"), "up": ("the up axis of a mesh file",
                                                                                  "z up")}
    for key, value in options.items():
        if value is None or any_file:
            continue
        named, nothing, drop = ((f"--{key} {value}", "no STRUCTURE is a mesh file", f"--{key}") if cli else
                                (f"{key}={value!r}", "no structure compared is a mesh file", "it"))
        raise OptionError(f"{named} is {meaning[key][0]}, but {nothing} (catalogue structures and specs are "
                          f"generated {meaning[key][1]}): drop {drop}")


def _check_methods(methods) -> list[str]:
    if isinstance(methods, str):          # "update,ipopt" as --methods takes it (it iterated 'u', 'p', ...)
        methods = methods.split(",")
    try:
        methods = [str(m).strip() for m in methods if str(m).strip()]
    except TypeError:
        raise OptionError(f"methods must be a list of {', '.join(METHODS)}, not {type(methods).__name__}") from None
    if not methods:
        raise OptionError(f"--methods is empty; give a comma list of {', '.join(METHODS)}")
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise OptionError(f"unknown method {bad[0]!r}{did_you_mean(bad[0], METHODS)}; choose from "
                          f"{', '.join(METHODS)} (comma list)")
    return list(dict.fromkeys(methods))


def _is_equilibrium(row) -> bool:
    """Whether a row's state is an equilibrium (residual within CONTRACT.md's 1e-9), converged or not: only then
    are its deviations a shape's (IPOPT's last iterate of an infeasible run moved the cross vault 115 diagonals)."""
    res = row.get("residual_max_rel")
    return res is not None and math.isfinite(res) and res <= RESIDUAL_TARGET


def _add_ratios(rows) -> None:
    """``rms_ratio_to_update`` and ``time_ratio_to_update`` against the update row of the same case; the RMS ratio
    only where both rows are equilibria (:func:`_is_equilibrium`: it gave 1894.85 for an infeasible IPOPT run)."""
    ref = {}
    for r in rows:
        if r["method"] == "update" and r.get("deviation_rms") is not None:
            ref[(r["structure"], r.get("size_requested"))] = r
    for r in rows:
        u = ref.get((r["structure"], r.get("size_requested")))
        r.setdefault("rms_ratio_to_update", None)
        r.setdefault("time_ratio_to_update", None)
        if u is None or r["method"] == "update":
            continue
        if (r.get("deviation_rms") is not None and u["deviation_rms"] > 0 and _is_equilibrium(r)
                and _is_equilibrium(u)):
            r["rms_ratio_to_update"] = r["deviation_rms"] / u["deviation_rms"]
        if r.get("time_s") is not None and u.get("time_s"):
            r["time_ratio_to_update"] = r["time_s"] / u["time_s"]


def compare(structures, sizes=None, methods=("update", "ipopt"), time_limit=None, outdir=None, warm_start=True,
            *, tol=1e-6, max_iters=5000, backend="auto", tna_options=None, warm_up=True, command=None,
            progress=None, supports=None, units=None, thickness=None, unit_weight=None, live_load=None,
            up=None) -> dict:
    """Run every structure and size through every method; return (and with ``outdir`` write) the comparison.

    Parameters
    ----------
    structures : sequence of str
        Catalogue names (:func:`formfind.structures.list_structures`), paths of ``.toml`` specs or of mesh files
        (run once, as they are; see :func:`variant_network`).
    sizes : sequence of int, optional
        Target vertex counts, each run for every structure; default: each structure's own default size.
    methods : sequence of {"update", "ipopt", "tna"}
        Methods to run. ``ipopt`` gives a cold row (``start = "input"``) and, with ``warm_start``, a row
        started from the update's result (``start = "warm"``).
    time_limit : float, optional
        Seconds per variant, given to the method itself; the variant's process is killed after
        ``time_limit + max(30, time_limit / 2)`` s (a row with ``status = "killed"``). Default: no limit.
    outdir : str or Path, optional
        Folder for ``comparison.csv``, ``comparison.md``, ``comparison.json``, ``comparison.png`` and
        ``convergence.png`` (written atomically). Default: nothing written.
    warm_start : bool
        Also run IPOPT from the update's result.
    tol, max_iters : float, int
        The update's stopping tolerance and iteration cap (IPOPT uses ``min(tol, 1e-9)``, as
        ``form_find(method="ipopt")``).
    backend : str
        The update's factorisation backend (``auto``, ``pardiso``, ``qdldl``, ``splu``, ...; recorded per row).
    tna_options : dict, optional
        Keyword arguments of :func:`formfind.tna.tna_form_find` (``alpha``, ``kmax``, ...).
    warm_up : bool
        Run each method once on a 25-vertex vault in its process before the timed run (default True; False
        only saves time where the timings do not matter).
    command : str, optional
        The command line recorded in the output (default: this process's ``sys.argv``).
    progress : callable, optional
        ``progress(line)`` after each row.
    supports : str or sequence, optional
        A support rule of :mod:`formfind.supports` (``corners``, ``below:0.1``, ...), vertex indices or a boolean
        mask (lists or numpy arrays) for every structure; default each structure's own (a mesh file: the supports it
        marks, else ``outer``).
    units : {"mm", "cm", "m"}, optional
        The unit of the mesh files' lengths; default the unit a file declares (3dm, DXF), else m. Refused where no
        structure is a mesh file.
    up : {"z", "y"}, optional
        The mesh files' up axis (:func:`formfind.formats.read_mesh_file`); default z. Refused where no structure
        is a mesh file.
    thickness, unit_weight, live_load : float, optional
        m, kN/m³, kN/m² per plan area, for every structure; default each structure's own (a mesh file: 0.1 m x
        20 kN/m³, no live load). Loads a file stores (``.sss``, COMPAS ``pz``) still replace the computed ones
        where they are given.

    Returns
    -------
    dict
        The content of ``comparison.json``: ``schema_version``, ``kind``, ``command``, ``versions``
        (numpy, scipy, casadi, ipopt, compas_tna, formfind, python), ``machine``, ``options`` and ``rows`` (one
        per (structure, size, method, start), with ``history`` per-iteration curves).

    Raises
    ------
    OptionError
        Unknown structure or method, a size below 10 or one that cannot fit in this machine's memory
        (:func:`formfind.structures.check_size_fits`), a non-positive time limit, a ``tol`` / ``max_iters`` /
        ``backend`` / ``tna_options`` value the method would refuse, ``units`` without a mesh file, an
        ``outdir`` that cannot be made (:func:`formfind.io.check_output_dir`) (all checked before the first
        variant runs). A structure or size given twice runs once.
    FormfindInputError
        A ``supports`` rule or a load a structure refuses (:class:`formfind.errors.SupportError`,
        :class:`formfind.errors.LoadError`), also before the first variant runs.
    """
    from .structures import check_size_fits, names_a_mesh_file
    names = _check_structures(structures)
    methods = _check_methods(methods)
    if sizes is not None:
        if isinstance(sizes, str):        # "150,1e3" as --sizes takes it (it iterated '1', '5', ...)
            sizes = parse_sizes(sizes, example="150,1e3", option="sizes")
        elif isinstance(sizes, numbers.Real):
            sizes = [sizes]
        try:
            sizes = list(sizes)
        except TypeError:
            raise OptionError(f"sizes must be a list of vertex counts, not {type(sizes).__name__}") from None
        for s in sizes:      # int() truncated 150.5 to 150 and read True as 1; text was a raw ValueError
            whole_number("sizes", s, minimum=10)
        sizes = list(dict.fromkeys(int(s) for s in sizes))
        if not sizes:
            raise OptionError(f"sizes must be vertex counts >= 10, got {sizes!r}")
        for size in sizes:
            check_size_fits(size, "--sizes")
    positive_number("time limit", time_limit, allow_none=True, unit="seconds")
    flag("warm_start", warm_start)       # "no" is truthy: it ran the warm start
    flag("warm_up", warm_up)
    tna_options = dict(tna_options or {})
    if tna_options:
        import inspect

        from .tna import check_tna_options, tna_form_find
        allowed = set(inspect.signature(tna_form_find).parameters) - {"network"}
        bad = sorted(set(tna_options) - allowed)
        if bad:
            raise OptionError(f"unknown compas_tna option {bad[0]!r}; use {', '.join(sorted(allowed))}")
        check_tna_options(**tna_options)
    # the options every variant gets, checked once here: a typo fails at once, not as an error row per variant
    from .solvers import check_backend
    positive_number("tol", tol)
    whole_number("max_iters", max_iters)
    check_backend(backend)
    loads = {name: value for name, value in (("thickness", thickness), ("unit_weight", unit_weight),
                                             ("live_load", live_load)) if value is not None}
    for name, value in loads.items():
        if isinstance(value, (list, tuple)) or getattr(value, "ndim", 0) > 0:
            raise OptionError(f"{name} must be one number for every structure compared, got an array; per-vertex "
                              f"values belong to one structure (form_find with a LoadCase)")
        if isinstance(value, numbers.Real) and not isinstance(value, bool):
            loads[name] = float(value)      # numpy scalars too, as JSON for the variants' processes
    if supports is not None and not isinstance(supports, str):
        import numpy as np
        supports = np.asarray(supports).tolist()    # indices or a mask, as JSON for the variants' processes
    if units is not None and units not in LENGTH_UNITS:
        raise OptionError(f"unknown units {units!r}; choose mm, cm or m")
    if up is not None and up not in UP_AXES:
        raise OptionError(f"unknown up axis {up!r}; choose z or y")
    notes = _check_network_options(names, sizes, supports, units, loads, up)
    if outdir is not None:
        from .io import check_output_dir
        check_output_dir(outdir)        # before the runs (minutes), not when their table is written
    if command is None:
        command = " ".join(shlex.quote(a) for a in [Path(sys.argv[0]).name] + sys.argv[1:])
    env = _case_env()
    hard = _hard_timeout(time_limit)
    plan = variants(methods, warm_start)
    rows = []
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="formfind-compare-") as tmp:
        for name in names:
            for size in (sizes if sizes and not names_a_mesh_file(name) else [None]):  # a mesh file: as it is
                state = Path(tmp) / f"state-{len(rows)}.npz"
                for method, start in plan:
                    spec = {"structure": name, "size": size, "method": method, "start": start,
                            "time_limit": None if time_limit is None else float(time_limit), "tol": float(tol),
                            "max_iters": int(max_iters), "backend": str(backend), "tna": tna_options,
                            "warm_up": bool(warm_up), "supports": supports, "units": units, "loads": loads,
                            "up": up,
                            "state_out": str(state) if method == "update" else None,
                            "state_in": str(state) if method != "update" else None}
                    row = _run_isolated(spec, hard, env)
                    rows.append(row)
                    if progress:
                        progress(_progress_line(row))
    _add_ratios(rows)
    result = {
        "schema_version": SCHEMA_VERSION, "kind": "comparison", "command": command, "versions": _versions(),
        "machine": _machine(),
        "options": {"structures": names, "sizes": sizes, "methods": methods, "variants": [list(v) for v in plan],
                    "time_limit": time_limit, "hard_timeout": hard, "warm_start": bool(warm_start), "tol": tol,
                    "max_iters": max_iters, "backend": backend, "tna_options": tna_options,
                    "supports": supports, "units": units, "up": up, "loads": loads},
        "reproducibility": "catalogue meshes are generated deterministically (noise seeds per row under 'seeds'); "
                           "no other randomness; each variant runs in its own process",
        "total_s": time.perf_counter() - t_start,
        "warnings": notes,
        "rows": rows,
    }
    if outdir is not None:
        write_comparison(result, outdir)
    return result


# ================================================================================================ output
def _fmt(v, spec=".3g"):
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if spec.endswith("f") and abs(v) >= 1e4:   # a failed row's ratio of 6e15 would print 16 digits
            spec = ".4g"
        return format(v, spec)
    return str(v)


def _progress_line(row) -> str:
    return (f"{row['structure']} n={row.get('n_vertices', row.get('size_requested'))} {row['method']}"
            f"[{row['start']}]: {row.get('status')} in {_fmt(row.get('time_s'))} s, residual "
            f"{_fmt(row.get('residual_max_rel'), '.2e')}, "
            + (f"rms deviation {_fmt(row.get('deviation_rms'))}" if _is_equilibrium(row) else "no equilibrium"))


def comparison_csv(result: dict) -> str:
    """The rows as CSV (header row; floats with 17 significant digits)."""
    buf = _io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_FIELDS)
    for r in result["rows"]:
        w.writerow(["" if r.get(k) is None else (repr(r[k]) if isinstance(r[k], float) else r[k])
                    for k in CSV_FIELDS])
    return buf.getvalue()


def comparison_markdown(result: dict) -> str:
    """The rows as a Markdown table, plus the versions and the command."""
    v = result["versions"]
    lines = ["# formfind compare", "", f"Command: `{result['command']}`", "",
             "Versions: " + ", ".join(f"{k} {v[k]}" for k in v if v[k]), "",
             f"Time limit per variant: {_fmt(result['options']['time_limit'])} s. Residual: CONTRACT.md "
             f"`residual_max_rel` (target <= 1e-9); deviations relative to the input's bounding-box diagonal; "
             f"`rms ratio` = RMS deviation / the update's RMS deviation in the same case; `time ratio` likewise.",
             "", _network_options_line(result["options"]),
             *[f"Warning: {w}\n" for w in result.get("warnings", [])],
             "| structure | n | method | start | status | conv. | time (s) | iters | residual | min w (kN/m) | "
             "tension edges | dev. max | dev. RMS | rms ratio | time ratio |",
             "| --- | ---: | --- | --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in result["rows"]:
        shape = _is_equilibrium(r)      # a state without equilibrium has no deviation worth tabling
        lines.append("| " + " | ".join([
            r["structure"], _fmt(r.get("n_vertices", r.get("size_requested"))), r["method"], r["start"],
            _fmt(r.get("status")), _fmt(r.get("converged")), _fmt(r.get("time_s")), _fmt(r.get("iterations")),
            _fmt(r.get("residual_max_rel"), ".1e"), _fmt(r.get("min_force_density"), ".2e"),
            _fmt(r.get("n_tension_edges")), _fmt(r.get("deviation_max") if shape else None, ".4g"),
            _fmt(r.get("deviation_rms") if shape else None, ".4g"), _fmt(r.get("rms_ratio_to_update"), ".4f"),
            _fmt(r.get("time_ratio_to_update"), ".3g")]) + " |")
    if not all(_is_equilibrium(r) for r in result["rows"] if r.get("residual_max_rel") is not None):
        lines += ["", f"Deviations are not shown for a state without equilibrium (residual above "
                      f"{RESIDUAL_TARGET:g}: a solver's last iterate, not a shape); comparison.csv has them."]
    bad = [r for r in result["rows"] if not r.get("converged")]
    if bad:
        lines += ["", "Not converged:", ""]
        lines += [f"- {line}" for line in _unconverged_lines(bad)]
    return "\n".join(lines) + "\n"


def _unconverged_lines(rows) -> list[str]:
    """One line per row that did not converge: its case, status and whole message (comparison.md, --verbose)."""
    return [f"{r['structure']} n={r.get('n_vertices', r.get('size_requested'))} {r['method']} [{r['start']}]: "
            f"{r.get('status')}: {r.get('message', '')}" for r in rows if not r.get("converged")]


def _network_options_line(options: dict) -> str:
    """The supports, loads and units every structure was given (a line and a blank one), or each its own."""
    loads = options.get("loads") or {}
    units = {"thickness": "m", "unit_weight": "kN/m³", "live_load": "kN/m²"}
    given = ([f"supports `{options['supports']}`"] if options.get("supports") else []) + \
        [f"{k} {_fmt(v)} {units[k]}" for k, v in loads.items()] + \
        ([f"mesh files read in {options['units']}"] if options.get("units") else []) + \
        ([f"mesh files read {options['up']} up"] if options.get("up") else [])
    if not given:
        return "Supports and loads: each structure's own (a mesh file: the supports it marks, else outer).\n"
    return "Every structure with " + ", ".join(given) + ".\n"


def _label(r) -> str:
    m = r["method"] if r["method"] != "ipopt" else f"ipopt {'cold' if r['start'] == 'input' else 'warm'}"
    return f"{r['structure']} n={r.get('n_vertices', r.get('size_requested'))} {m}"


def _plot_deviation_time(path: Path, result: dict) -> None:
    import matplotlib
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    markers = {"update": "o", "ipopt input": "s", "ipopt warm": "^", "tna input": "D"}
    drawn = 0
    for r in result["rows"]:
        if r.get("deviation_rms") is None or r.get("time_s") is None or not _is_equilibrium(r):
            continue     # a state without equilibrium is no shape to place (it stretched the axis to 115)
        key = f"{r['method']} {r['start']}" if r["method"] != "update" else "update"
        h = r.get("history") or {}
        if r["method"] == "update" and h.get("deviation") and h.get("time"):
            ax.plot([t for t in h["time"]], h["deviation"], linewidth=0.8, alpha=0.5, color="0.5")
        ax.scatter([max(r["time_s"], 1e-4)], [max(r["deviation_rms"], 1e-16)], marker=markers.get(key, "x"),
                   s=36, label=_label(r), edgecolors="k" if r.get("converged") else "r", linewidths=0.8)
        drawn += 1
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel("RMS deviation / bbox diagonal (grey: update's max deviation per iteration)")
    ax.set_title("deviation against time (red edge: not converged; states without equilibrium left out)")
    ax.grid(True, which="both", alpha=0.3)
    if drawn and drawn <= 24:
        ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_comparison(result: dict, outdir) -> Path:
    """Write the five files of a comparison into ``outdir`` atomically (a temporary sibling renamed into place)."""
    from .io import atomic_output_dir
    from .viz import plot_convergence
    outdir = Path(outdir)
    with atomic_output_dir(outdir) as tmp:
        tmp = Path(tmp)
        files = ["comparison.csv", "comparison.md", "comparison.json", "comparison.png"]
        (tmp / "comparison.csv").write_text(comparison_csv(result))
        (tmp / "comparison.md").write_text(comparison_markdown(result))
        _plot_deviation_time(tmp / "comparison.png", result)
        hist = {}
        for r in result["rows"]:
            h = r.get("history") or {}
            if h.get("residual") or h.get("change") or h.get("inf_pr"):
                entry = {"residual": h.get("inf_pr") if r["method"] == "ipopt" else h.get("residual"),
                         "change": h.get("change")}
                hist[_label(r) + (" (inf_pr)" if r["method"] == "ipopt" else "")] = {
                    k: [float("nan") if x is None else x for x in v] for k, v in entry.items() if v}
        if hist:
            plot_convergence(tmp / "convergence.png", hist, keys=("residual", "change"),
                             title="update: residual and change; IPOPT: inf_pr")
            files.append("convergence.png")
        result["files"] = files
        (tmp / "comparison.json").write_text(json.dumps(result, indent=1, default=str) + "\n")
    return outdir


# ================================================================================================ command line
def _parse_sizes(text):
    """``--sizes``, or None (each structure's own default size) when it is not given."""
    return None if text is None else parse_sizes(text, example="150,1e3")


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``compare`` arguments to ``parser`` (shared names: ``-o/--out``, ``--tol``, ``--max-iters``,
    ``--supports``, ``--units``)."""
    parser.add_argument("structures", nargs="*", metavar="STRUCTURE",
                        help="catalogue names (formfind structures), .toml spec paths or mesh files (run as they "
                             "are, once: the supports they mark, else outer; 0.1 m x 20 kN/m3)")
    parser.add_argument("--supports", default=None,
                        help="support rule for every structure (as formfind solve; default each structure's own, a "
                             "mesh file's marked supports else outer)")
    add_mesh_file_arguments(parser, several=True)
    parser.add_argument("--thickness", type=float, default=None,
                        help="m, for every structure (default each structure's own, 0.1 for mesh files)")
    parser.add_argument("--unit-weight", type=float, default=None,
                        help="kN/m3, for every structure (default each structure's own, 20 for mesh files)")
    parser.add_argument("--live-load", type=float, default=None,
                        help="kN/m2 per plan area, for every structure (default each structure's own, 0 for mesh "
                             "files)")
    parser.add_argument("--sizes", default=None,
                        help="comma list of target vertex counts, 1e3 notation accepted (default: each "
                             "structure's own size)")
    parser.add_argument("--methods", "--method", dest="methods", default="update,ipopt",
                        help="comma list of update, ipopt, tna (default update,ipopt); ipopt runs cold and warm; "
                             "--method is the same option (the name solve and param use)")
    parser.add_argument("--no-warm-start", action="store_true",
                        help="do not run IPOPT from the update's result (cold start only)")
    parser.add_argument("--time-limit", type=float, default=None,
                        help="seconds per variant (the process is killed after the limit plus max(30 s, half of "
                             "it)); default none")
    parser.add_argument("--tol", type=float, default=1e-6, help="the update's tolerance (default 1e-6)")
    parser.add_argument("--max-iters", type=int, default=5000, help="the update's iteration cap (default 5000)")
    parser.add_argument("--backend", default="auto",
                        help="the update's factorisation backend (default auto; see formfind solve --help)")
    parser.add_argument("--tna-alpha", type=float, default=None, help="compas_tna alpha (default 100: plan kept)")
    parser.add_argument("--tna-kmax", type=int, default=None,
                        help="compas_tna horizontal iterations (default 500)")
    parser.add_argument("-o", "--out", default=None, metavar="OUTDIR", help="output folder (required)")
    parser.add_argument("--json", action="store_true", help="print comparison.json on stdout")
    talk = parser.add_mutually_exclusive_group()
    talk.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    talk.add_argument("--verbose", action="store_true",
                      help="also print the whole message of every row that did not converge")
    parser.add_argument("--run-case", default=None, help=argparse.SUPPRESS)  # internal: one variant, JSON spec
    parser.add_argument("--case-out", default=None, help=argparse.SUPPRESS)  # internal: where its row goes
    return parser


def _case_main(args) -> int:
    spec = json.loads(args.run_case)
    row = run_variant(spec)
    from .io import atomic_write_text
    atomic_write_text(args.case_out, json.dumps(row, default=str))
    return 0


def main(args) -> int:
    """``formfind compare`` (exit 0 when every row was written; bad input raises FormfindInputError: exit 2)."""
    if getattr(args, "run_case", None):
        return _case_main(args)
    if not args.structures:
        raise OptionError("give at least one STRUCTURE, e.g. formfind compare pavilion-vault dome-tri -o cmp")
    if not args.out:
        raise OptionError("give the output folder with -o OUTDIR")
    methods = [m for m in str(args.methods).split(",")]
    # options of a method the run does not include were dropped without a word
    unused = [option for option, given, method in (("--tna-alpha", args.tna_alpha is not None, "tna"),
                                                   ("--tna-kmax", args.tna_kmax is not None, "tna"),
                                                   ("--no-warm-start", args.no_warm_start, "ipopt"))
              if given and method not in [m.strip() for m in methods]]
    if unused:
        raise unused_options_error(unused, f"of a method this comparison does not run (--methods {args.methods})",
                                   "add the method to --methods")
    tna = {}
    if args.tna_alpha is not None:
        tna["alpha"] = args.tna_alpha
    if args.tna_kmax is not None:
        tna["kmax"] = args.tna_kmax
    argv = getattr(args, "argv", None)
    command = ("formfind " + " ".join(shlex.quote(a) for a in argv)) if argv else None
    quiet = bool(args.quiet)
    from .structures import names_a_mesh_file
    any_file = any(names_a_mesh_file(s) for s in args.structures)
    _refuse_file_options_without_files(any_file, {"up": args.up, "units": args.units}, cli=True)
    # the commands read a mesh file in m unless --units says otherwise (CONTRACT.md), as formfind solve does
    units = args.units or ("m" if any_file else None)
    result = compare(args.structures, sizes=_parse_sizes(args.sizes), methods=methods, time_limit=args.time_limit,
                     outdir=args.out, warm_start=not args.no_warm_start, tol=args.tol, max_iters=args.max_iters,
                     backend=args.backend, tna_options=tna, command=command, supports=args.supports or None,
                     units=units, up=args.up, thickness=args.thickness, unit_weight=args.unit_weight,
                     live_load=args.live_load,
                     progress=None if quiet else (lambda line: print(line, file=sys.stderr, flush=True)))
    if args.json:
        from .output import json_text
        sys.stdout.write(json_text(result, indent=None))
    elif not quiet:
        print(f"{len(result['rows'])} rows -> {args.out}", file=sys.stderr)
    if getattr(args, "verbose", False):
        for line in _unconverged_lines(result["rows"]):
            print(f"  {line}", file=sys.stderr)
    return 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m formfind.compare",
                                description="Compare update, IPOPT and compas_tna on catalogue structures. "
                                            "Example: python -m formfind.compare pavilion-vault --sizes 150 -o cmp")
    return add_arguments(p)


def _module_main(argv=None) -> int:
    """``python -m formfind.compare [ARGS]`` (and a worker's ``--run-case``): the same options, messages and exit
    codes as ``formfind compare``."""
    args = _parser().parse_args(argv)
    if not args.run_case:
        args.argv = ["compare", *(sys.argv[1:] if argv is None else argv)]
    from .cli import run_command      # the command line's error contract, as `formfind compare` has it
    return run_command(main, args)


if __name__ == "__main__":  # pragma: no cover - exercised through subprocesses
    raise SystemExit(_module_main())
