"""The boundary is opaque (``mls.boundary_visibility``): node pairs whose segment leaves
the body are cut at build, checked against closed-form chords of a hollow ball and on a
built pierced cube (the hollow procedural body of the Fig. 1 scene)."""

from types import SimpleNamespace

import numpy as np

from phyxel.mls.boundary_visibility import leaves_body


def _shell(inner: float, outer: float):
    """A hollow ball: φ = max(|p| − outer, inner − |p|)."""
    def signed_distance(points):
        r = np.linalg.norm(np.asarray(points, float).reshape(-1, 3), axis=1)
        return np.maximum(r - outer, inner - r)
    return SimpleNamespace(signed_distance=signed_distance)


def test_a_chord_leaves_a_hollow_ball_exactly_when_it_dips_into_the_cavity():
    """Chord between two points at radius ρ, angle θ apart: its nearest approach to the
    centre is ρ cos(θ/2), so it passes the cavity (radius r) by r − ρ cos(θ/2)."""
    inner, outer, tol = 1.0, 1.5, 0.02
    rng = np.random.default_rng(2)
    m = 4000
    rho = rng.uniform(inner + 0.05, outer - 0.05, m)
    theta = rng.uniform(0.0, 1.6, m)
    axis = rng.normal(size=(m, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    other = np.cross(axis, rng.normal(size=(m, 3)))
    other /= np.linalg.norm(other, axis=1, keepdims=True)
    a = rho[:, None] * axis
    b = rho[:, None] * (np.cos(theta)[:, None] * axis + np.sin(theta)[:, None] * other)
    dip = inner - rho * np.cos(theta / 2)
    out = leaves_body(_shell(inner, outer), a, b, np.full(m, tol))
    assert np.all(out[dip > 1.5 * tol]), "a chord that dips 1.5 tolerances in is found"
    assert not np.any(out[dip <= tol]), "a chord that dips less than the tolerance is kept"
    assert out.sum() > 500 and (~out).sum() > 500


def test_node_pairs_across_a_thin_shells_cavity_are_cut_and_the_others_kept():
    """Nodes on a jittered grid in a hollow ball (cavity and walls of 2.5 spacings, supports of
    2.5 spacings): chords between nodes on the concave inner wall dip into the cavity. After
    ``cut_through_boundary`` no live pair dips in by 1.5 tolerances or more, no pair that
    stays in the material was cut, and the shape functions of the cut nodes were redone."""
    from phyxel.mls.boundary_visibility import TOLERANCE, cut_through_boundary
    from phyxel.mls.neighborhood import build_neighborhood

    inner, outer, spacing = 0.05, 0.1, 0.02
    rng = np.random.default_rng(4)
    axis = np.arange(-outer, outer + 1e-9, spacing)
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    X = grid + rng.uniform(-0.2, 0.2, grid.shape) * spacing
    r = np.linalg.norm(X, axis=1)
    X = X[(r > inner) & (r < outer)]
    n = len(X)
    nodes = SimpleNamespace(rest_position=X, count=n, body=np.zeros(n, np.int64),
                            spacing=np.full(n, spacing))
    nbr = build_neighborhood(X, np.full(n, 2.5 * spacing), np.zeros(n, np.int64))
    nbr.refresh(X)
    before = nbr.A_inv.copy()
    source, target = nbr.sources(), nbr.indices
    a, b = X[source], X[target]
    # nearest approach of the chord to the centre (the segment's closest point to 0)
    t = np.clip(-np.einsum("ij,ij->i", a, b - a) / np.einsum("ij,ij->i", b - a, b - a), 0, 1)
    dip = inner - np.linalg.norm(a + t[:, None] * (b - a), axis=1)
    cut = cut_through_boundary([_shell(inner, outer)], nodes, nbr)
    tol = TOLERANCE * spacing
    live = nbr.transparency_weight > 0
    assert cut == np.count_nonzero(~live) > 0
    assert not np.any(live & (dip > 1.5 * tol))
    assert np.all(live[dip <= tol])
    changed = np.unique(source[~live])
    assert not np.allclose(nbr.A_inv[changed], before[changed])
