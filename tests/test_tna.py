"""formfind.tna: compas_tna's horizontal + vertical equilibrium through formfind's metrics."""
from __future__ import annotations

import numpy as np
import pytest

from formfind import metrics
from formfind.errors import MeshError, OptionError
from formfind.structures import load_structure
from formfind.thrust import ThrustNetwork
from formfind.tna import tna_available, tna_form_find

needs_tna = pytest.mark.skipif(not tna_available(), reason="compas_tna not installed (pip install formfind[compare])")


def _net(name="pavilion-vault", size=100):
    return ThrustNetwork.from_structure(load_structure(name, size=size))


@needs_tna
def test_vault_converges_compression_only_at_the_rise():
    net = _net()
    r = tna_form_find(net, rise=2.0, kmax=500)
    assert r.method == "tna" and r.converged, r.message
    assert r.residual_max_rel <= 1e-9
    assert r.extra["n_tension_edges"] == 0 and r.weights[r.active].min() > 0
    # the rise is formfind's definition: max free z - min support z (compas_tna's zmax is absolute)
    assert r.rise == pytest.approx(2.0, rel=1e-7)
    # supports stay, plan kept with alpha=100, the loads are formfind's (density 0)
    s = net.supports
    np.testing.assert_array_equal(r.vertices[s], net.mesh.vertices[s])
    np.testing.assert_allclose(r.vertices[:, :2], net.mesh.vertices[:, :2], atol=1e-12)
    np.testing.assert_allclose(r.loads, net.vertex_loads())


@needs_tna
def test_sign_convention_loads_down_network_above_supports():
    net = _net()
    r = tna_form_find(net, kmax=300)
    free = r.free & net.mesh.referenced
    assert r.vertices[free, 2].min() > r.vertices[net.supports, 2].min()
    react = metrics.reactions(r.vertices, r.weights, net.mesh.edges, net.supports, r.loads)
    total = react.sum(axis=0) + np.array([0.0, 0.0, -r.loads.sum()])
    assert np.abs(total).max() <= 1e-8 * r.loads.sum()
    assert react[:, 2].sum() == pytest.approx(r.loads.sum(), rel=1e-9)


@needs_tna
def test_unconverged_horizontal_is_reported_not_hidden():
    r = tna_form_find(_net("pavilion-vault-noisy", 100), kmax=1)
    assert not r.converged and r.status in ("residual", "tension")
    assert r.residual_max_rel > 1e-9 and "not converged" in r.message


@needs_tna
def test_repeated_calls_do_not_share_state():
    a, b = _net(size=100), _net("dome-quad", size=120)
    rb_alone = tna_form_find(b, kmax=50)
    tna_form_find(a, kmax=50)
    rb_again = tna_form_find(b, kmax=50)
    np.testing.assert_allclose(rb_again.vertices, rb_alone.vertices, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rb_again.weights, rb_alone.weights, rtol=1e-12, atol=0)


@needs_tna
def test_edge_only_network_is_rejected():
    with pytest.raises(MeshError, match="faces"):
        tna_form_find(_net("arch", 30))


@needs_tna
@pytest.mark.parametrize("kw, match", [({"alpha": 150}, "alpha"), ({"kmax": 0}, "kmax"), ({"rise": -1}, "rise"),
                                       ({"horizontal": "numpy"}, "horizontal"),
                                       # raw numpy TypeErrors / a silently truncated count before:
                                       ({"alpha": "50"}, "alpha must be in"), ({"rise": "2"}, "rise must be"),
                                       ({"kmax": 2.5}, "kmax must be a whole number"),
                                       ({"vertical_kmax": "9"}, "vertical_kmax must be"),
                                       ({"xtol": -1.0}, "xtol must be a positive number")])
def test_bad_options(kw, match):
    with pytest.raises(OptionError, match=match):
        tna_form_find(_net(size=25), **kw)


def test_missing_compas_tna_is_a_clear_option_error(monkeypatch):
    import formfind.tna as tna
    monkeypatch.setattr(tna, "tna_available", lambda: False)
    with pytest.raises(OptionError, match="compas_tna is not installed.*pip install"):
        tna.tna_form_find(_net(size=25))


@needs_tna
def test_the_datum_does_not_change_compas_tnas_network():
    """compas_tna's vertical_from_zmax depends on the height of the datum: the pavilion vault with its supports at
    z = 430 m came out at deviation 0.063 of the diagonal instead of 0.030, at z = -1.25 m at 0.89, both called
    converged; at (2.6e6, 1.2e6) m in plan its horizontal equilibrium stopped at residual 2e-9. The adapter
    gives it the network with the lowest support at z = 0 (and site coordinates moved), so the network is the
    origin's, in the input's coordinates, with zmax in the input's heights."""
    net = _net(size=400)
    base = tna_form_find(net)
    assert base.converged
    for shift in ((0.0, 0.0, 430.0), (0.0, 0.0, -1.25), (2.6e6, 1.2e6, 430.0)):
        moved = ThrustNetwork(net.mesh.with_vertices(net.mesh.vertices + np.asarray(shift)), net.supports,
                              net.loads)
        r = tna_form_find(moved)
        assert r.converged and r.residual_max_rel <= 1e-9, (shift, r.message)
        assert np.abs(r.vertices - np.asarray(shift) - base.vertices).max() <= 1e-6 * net.mesh.bbox_diagonal
        assert r.extra["zmax"] == pytest.approx(base.extra["zmax"] + shift[2], abs=1e-9)
        np.testing.assert_array_equal(r.vertices[net.supports], moved.mesh.vertices[net.supports])
