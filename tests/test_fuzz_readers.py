"""Fuzz the mesh readers: mutated OBJ/OFF/PLY/.sss inputs end in a mesh or a FormfindInputError, nothing else.

Each example starts from a small valid file, applies one to four mutations (delete / duplicate / replace /
insert bytes, delete / duplicate / swap lines, replace a token by a hostile one, truncate) and reads the result.
The read must return a :class:`PolygonMesh` (or :class:`SSSNetwork`) whose arrays are consistent, or raise a
:class:`FormfindInputError` subclass; any other exception, warning other than :class:`FormfindWarning`, or a read
taking more than a few seconds fails the test. The number of inputs tried is printed by the last test.
"""
from __future__ import annotations

import os
import signal
import struct
import warnings
from collections import Counter

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from formfind.errors import FormfindInputError, FormfindWarning
from formfind.io import SSSNetwork, read_mesh, read_sss
from formfind.mesh import PolygonMesh

TRIED: Counter = Counter()
OUTCOMES: Counter = Counter()

OBJ = b"""# small mixed mesh
v 0 0 0
v 1 0 0
v 2 0 0.5
v 0 1 0
v 1 1 0.25
v 2 1 0
v 1 2 1e-1
vt 0 0
vn 0 0 1
o part
f 1/1 2/1 5/1 4/1
f 2//1 3//1 6//1 5//1
f -3 -2 -1
l 3 6 7
"""

OFF = b"""OFF
# a quad and two triangles
7 3 0
0 0 0
1 0 0
2 0 0.5
0 1 0
1 1 0.25
2 1 0
1 2 0.1
4 0 1 4 3
3 1 2 5
3 4 5 6
"""

PLY = b"""ply
format ascii 1.0
comment fuzz seed
element vertex 6
property float x
property float y
property double z
property uchar red
element face 2
property list uchar int vertex_indices
property float q
element edge 1
property int vertex1
property int vertex2
end_header
0 0 0 1
1 0 0 2
2 0 0.5 3
0 1 0 4
1 1 0.25 5
2 1 0 6
4 0 1 4 3 0.5
3 1 2 5 0.5
4 2
"""


def _binary_ply(endian: str) -> bytes:
    e = "<" if endian == "little" else ">"
    head = (f"ply\nformat binary_{endian}_endian 1.0\nelement vertex 5\nproperty double x\nproperty double y\n"
            f"property double z\nproperty uchar flag\nelement face 2\nproperty list uchar int vertex_indices\n"
            f"end_header\n").encode()
    body = b"".join(struct.pack(e + "dddB", *p, 1) for p in [(0, 0, 0), (1, 0, 0), (1, 1, 0.5), (0, 1, 0),
                                                              (2, 0.5, 0)])
    body += struct.pack(e + "B4i", 4, 0, 1, 2, 3) + struct.pack(e + "B3i", 3, 1, 4, 2)
    return head + body


SSS = b"""v 0 0 0 0 1 0
v 2 0 0 0 1 0
v 2 0 2 0 1 0
v 0 0 2 0 1 0
v 1 -0.5 1 2.5 0 0
f 3 0 1 4
f 3 1 2 4
f 3 2 3 4
f 3 3 0 4
e 0 1 0 0 0
e 1 4 0 0 0
e 0 2 0 0 0
"""

SEEDS = {"obj": OBJ, "off": OFF, "ply": PLY, "plyle": _binary_ply("little"), "plybe": _binary_ply("big"),
         "sss": SSS}
SUFFIX = {"obj": ".obj", "off": ".off", "ply": ".ply", "plyle": ".ply", "plybe": ".ply", "sss": ".sss"}

HOSTILE = [b"", b"-1", b"0", b"-0", b"1", b"2", b"3", b"255", b"256", b"-2147483648", b"4294967295",
           b"99999999999999999999999", b"1e309", b"-1e309", b"nan", b"inf", b"1.5", b"0x10", b"1_0", b"x", b"#",
           b"\\", b"/", b"1//", b"//1", b"f", b"v", b"l", b"e", b"element", b"property", b"list", b"end_header",
           b"OFF", b"ply", b"\xff\xfe", b"\x00", b"\xc3\xa9", b"\r", b"\n", b"\t", b" " * 5]


@st.composite
def mutation(draw, n: int):
    kind = draw(st.sampled_from(["del_bytes", "dup_bytes", "replace_byte", "insert_bytes", "del_line", "dup_line",
                                 "swap_lines", "token", "token", "token", "truncate"]))
    a = draw(st.integers(0, max(n - 1, 0)))
    b = draw(st.integers(0, 12))
    payload = draw(st.one_of(st.binary(min_size=1, max_size=6), st.sampled_from(HOSTILE)))
    return kind, a, b, payload


def mutate(data: bytes, ops) -> bytes:
    for kind, a, b, payload in ops:
        n = len(data)
        if n == 0:
            break
        a %= n
        if kind == "del_bytes":
            data = data[:a] + data[a + b + 1:]
        elif kind == "dup_bytes":
            data = data[:a + b + 1] + data[a:]
        elif kind == "replace_byte":
            data = data[:a] + payload[:1] + data[a + 1:]
        elif kind == "insert_bytes":
            data = data[:a] + payload + data[a:]
        elif kind == "truncate":
            data = data[:a]
        elif kind in ("del_line", "dup_line", "swap_lines"):
            lines = data.split(b"\n")
            i = a % len(lines)
            j = (i + b + 1) % len(lines)
            if kind == "del_line":
                del lines[i]
            elif kind == "dup_line":
                lines.insert(i, lines[i])
            else:
                lines[i], lines[j] = lines[j], lines[i]
            data = b"\n".join(lines)
        else:  # replace a whitespace-separated token
            toks = data.split(b" ")
            i = a % len(toks)
            tail = b"\n" if toks[i].endswith(b"\n") else b""
            toks[i] = payload + tail
            data = b" ".join(toks)
    return data


class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang("a single read took more than 5 s")


def check_read(kind: str, data: bytes, tmp_dir) -> None:
    path = tmp_dir / f"fuzz{SUFFIX[kind]}"
    path.write_bytes(data)
    TRIED[kind] += 1
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(5)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            warnings.simplefilter("ignore", FormfindWarning)
            try:
                out = read_sss(path) if kind == "sss" else read_mesh(path)
            except FormfindInputError as exc:
                assert str(path) in str(exc), f"error does not name the file: {exc}"
                OUTCOMES["error"] += 1
                return
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    OUTCOMES["mesh"] += 1
    mesh = out.mesh if kind == "sss" else out
    assert isinstance(out, SSSNetwork if kind == "sss" else PolygonMesh)
    n = mesh.n_vertices
    assert mesh.vertices.shape == (n, 3) and mesh.vertices.dtype == np.float64
    assert np.isfinite(mesh.vertices).all()
    assert mesh.face_indices.size == 0 or (0 <= mesh.face_indices.min() and mesh.face_indices.max() < n)
    assert mesh.lines.size == 0 or (0 <= mesh.lines.min() and mesh.lines.max() < n)
    if kind == "sss":
        assert out.loads.shape == (n,) and out.pinned.shape == (n,) and out.pinned.dtype == bool


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


@pytest.mark.parametrize("kind", sorted(SEEDS))
def test_seeds_are_valid(kind, fuzz_dir):
    check_read(kind, SEEDS[kind], fuzz_dir)
    assert OUTCOMES["error"] == 0


# These counts keep the whole file well under 30 s; FORMFIND_FUZZ_EXAMPLES=5000 for a long run.
_N = int(os.environ.get("FORMFIND_FUZZ_EXAMPLES", "300"))
FUZZ = settings(max_examples=_N, deadline=None, database=None, derandomize=False,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@pytest.mark.parametrize("kind", sorted(SEEDS))
@FUZZ
@given(data=st.data())
def test_mutated_input_ends_in_mesh_or_typed_error(kind, fuzz_dir, data):
    seed = SEEDS[kind]
    ops = data.draw(st.lists(mutation(len(seed)), min_size=1, max_size=4), label="mutations")
    check_read(kind, mutate(seed, ops), fuzz_dir)


@pytest.mark.parametrize("kind", sorted(SEEDS))
@settings(FUZZ, max_examples=max(1, (2 * _N) // 3))
@given(raw=st.binary(max_size=200))
def test_random_bytes_end_in_mesh_or_typed_error(kind, fuzz_dir, raw):
    # random bytes behind a valid header line of the format
    head = SEEDS[kind].split(b"\n", 1)[0] + b"\n" if kind != "sss" else b""
    check_read(kind, head + raw, fuzz_dir)


def test_zz_report_inputs_tried(capsys):
    total = sum(TRIED.values())
    with capsys.disabled():
        print(f"\nfuzz: {total} inputs tried ({dict(sorted(TRIED.items()))}); "
              f"outcomes {dict(OUTCOMES)}")
    assert total > 0
