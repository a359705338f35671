"""Tests of formfind.notebook: the PNG and HTML a result shows in Jupyter."""
from __future__ import annotations

import base64
import io
import re

import numpy as np
import pytest

from formfind import notebook as NB


@pytest.fixture(scope="module")
def results():
    from formfind.structures import load_structure
    from formfind.thrust import ThrustNetwork, form_find

    a = form_find(ThrustNetwork.from_structure(load_structure("cross-vault", size=100)), tol=1e-6)
    b = form_find(ThrustNetwork.from_structure(load_structure("pavilion-vault", size=100)), tol=1e-6)
    return a, b


def decode(png: bytes) -> np.ndarray:
    from matplotlib.image import imread
    return imread(io.BytesIO(png), format="png")


def test_png_is_a_picture_that_depends_on_the_result(results):
    a, b = results
    pa, pb = NB.result_png(a, size=(320, 240)), NB.result_png(b, size=(320, 240))
    assert pa[:8] == b"\x89PNG\r\n\x1a\n"
    ia, ib = decode(pa), decode(pb)
    assert ia.shape[:2] == (240, 320)
    assert ia[..., :3].std() > 0.02, "blank canvas"
    assert ia.shape != ib.shape or np.abs(ia - ib).mean() > 1e-3


def test_matplotlib_fallback(results):
    png = NB.result_png(results[0], size=(300, 200), backend="matplotlib")
    assert decode(png)[..., :3].std() > 0.02


def test_html_has_picture_table_and_status(results):
    a = results[0]
    h = NB.result_html(a, size=(300, 200))
    m = re.search(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', h)
    assert m and base64.b64decode(m.group(1))[:4] == b"\x89PNG"
    s = a.summary()
    assert "converged" in h and f"{s['total_load']:.4g} kN" in h
    for key in ("residual_max_rel", "deviation_max", "max_force", "n_vanishing_edges"):
        assert f">{key}<" in h


def test_html_survives_a_failing_picture(results, monkeypatch):
    def boom(*a, **k):
        raise RuntimeError("no renderer here")
    monkeypatch.setattr(NB, "result_png", boom)
    h = NB.result_html(results[0])
    assert "picture not available: no renderer here" in h and ">iterations<" in h


def test_perfect_result_displays():
    from formfind import testing as T
    from formfind.perfect import perfect_laplacian

    r = perfect_laplacian(T.make_class_mesh("delaunay_square", np.random.default_rng(1)))
    png = NB.result_png(r, size=(240, 240), backend="matplotlib")
    assert decode(png)[..., :3].std() > 0.02
    rows = dict(NB.summary_rows(r))
    assert rows["kind"] == "perfect" and "perfect_laplacian_exists" in rows
