"""Fish surface mesh (issue 5, part 1): closed surfaces, rings on the backbone, normals, fins."""

from __future__ import annotations

import numpy as np
import pytest

from school.errors import SchoolError
from school.viz.mesh import (FIN, fill_surface, fish_polydata, fish_template, straight_backbone, surface_faces)


def bent_backbone(n: int, length: float = 0.3, seed: int = 0) -> np.ndarray:
    """(n+1, 3) equal-segment backbone, head first, bent sideways and pitched (a swimming C/S shape)."""
    rng = np.random.default_rng(seed)
    theta = np.cumsum(rng.normal(0.0, 0.25, n))            # yaw of each segment
    pitch = 0.3 * np.sin(np.linspace(0, np.pi, n))
    seg = np.stack([np.cos(theta) * np.cos(pitch), np.sin(theta) * np.cos(pitch), np.sin(pitch)], axis=1)
    pts = np.vstack([np.zeros(3), np.cumsum(-seg * (length / n), axis=0)])
    return pts + rng.normal(0, 1.0, 3)


def directed_edges(faces: np.ndarray) -> np.ndarray:
    return np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])


@pytest.mark.parametrize("n", range(8, 41))
def test_surface_closed_for_8_to_40_segments(n):
    """Requirement: the body surface is closed for n = 8..40 (no open edges, manifold,
    every edge used once in each direction, so consistently wound, enclosing a positive volume)."""
    tpl = fish_template(n)
    mesh = fish_polydata(tpl, bent_backbone(n, seed=n)[None], 0.3, dtype=np.float64)
    assert mesh.n_open_edges == 0
    assert mesh.is_manifold
    e = directed_edges(tpl.faces)
    pairs = {tuple(x) for x in e}
    assert len(pairs) == len(e)                              # no directed edge twice
    assert all((b, a) in pairs for a, b in e)                # each edge has its twin
    p = np.asarray(mesh.points)
    f = tpl.faces
    vol = np.einsum("ij,ij->i", p[f[:, 0]], np.cross(p[f[:, 1]], p[f[:, 2]])).sum() / 6.0
    assert vol > 0.0


@pytest.mark.parametrize("rings,ring_points", [(3, 4), (10, 8), (14, 10), (24, 16)])
def test_surface_closed_at_every_level_of_detail(rings, ring_points):
    """Requirement: closed surface also at the reduced and raised levels of detail the renderer uses."""
    tpl = fish_template(20, rings=rings, ring_points=ring_points)
    mesh = fish_polydata(tpl, bent_backbone(20)[None], 0.3, dtype=np.float64)
    assert mesh.n_open_edges == 0 and mesh.is_manifold


def _distance_to_polyline(q: np.ndarray, bb: np.ndarray) -> np.ndarray:
    a, b = bb[:-1], bb[1:]
    ab = b - a
    t = np.clip(np.einsum("qij,ij->qi", q[:, None, :] - a[None], ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
    near = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(q[:, None, :] - near, axis=2).min(axis=1)


@pytest.mark.parametrize("n", [8, 13, 20, 40])
def test_ring_centres_on_the_backbone(n):
    """Requirement: the centre of each vertex ring lies on the backbone to 1e-6 (m)."""
    tpl = fish_template(n)
    bbs = np.stack([bent_backbone(n, seed=s) for s in range(3)])
    V = tpl.n_vertices
    pts = np.zeros((3 * V, 3))
    nrm = np.zeros((3 * V, 3))
    fill_surface(tpl, bbs, np.full(3, 0.3), np.ones(3, bool), pts, nrm)
    for f in range(3):
        rings = pts[f * V + tpl.ring_start: f * V + tpl.ring_start + tpl.rings * tpl.ring_points]
        centres = rings.reshape(tpl.rings, tpl.ring_points, 3).mean(axis=1)
        assert _distance_to_polyline(centres, bbs[f]).max() < 1e-6
        # and at the station it was built for (s along the equal segments)
        x = tpl.ring_s * n
        j = np.minimum(np.floor(x).astype(int), n - 1)
        u = (x - j)[:, None]
        expect = bbs[f][j] + u * (bbs[f][j + 1] - bbs[f][j])
        assert np.abs(centres - expect).max() < 1e-6


def test_normals_unit_and_outward():
    """Requirement: the surface has normals; they are unit length and point out of the body."""
    n = 20
    tpl = fish_template(n)
    bb = bent_backbone(n)
    mesh = fish_polydata(tpl, bb[None], 0.3, dtype=np.float64)
    nrm = np.asarray(mesh.point_data["Normals"])
    assert np.allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-9)
    p = np.asarray(mesh.points)
    sl = slice(tpl.ring_start, tpl.ring_start + tpl.rings * tpl.ring_points)
    ring = p[sl].reshape(tpl.rings, tpl.ring_points, 3)
    out = ring - ring.mean(axis=1, keepdims=True)
    assert (np.einsum("rmk,rmk->rm", out, nrm[sl].reshape(ring.shape)) > 0).all()


def test_rigid_motion_moves_the_surface_rigidly():
    """Requirement: the surface follows the backbone (a rotated, shifted backbone gives the rotated, shifted
    surface — about the vertical axis, since the dorsal side is kept up)."""
    n = 16
    tpl = fish_template(n)
    bb = bent_backbone(n)
    c, s = np.cos(0.7), np.sin(0.7)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    shift = np.array([3.0, -2.0, 1.5])
    a = np.asarray(fish_polydata(tpl, bb[None], 0.3, dtype=np.float64).points)
    b = np.asarray(fish_polydata(tpl, (bb @ R.T + shift)[None], 0.3, dtype=np.float64).points)
    assert np.abs(a @ R.T + shift - b).max() < 1e-9


def test_size_scales_with_length():
    """Requirement: predators are built the same way at their size (the surface scales with length)."""
    n = 24
    tpl = fish_template(n)
    small = np.asarray(fish_polydata(tpl, straight_backbone(n, 0.3)[None], 0.3, dtype=np.float64).points)
    big = np.asarray(fish_polydata(tpl, straight_backbone(n, 1.2)[None], 1.2, dtype=np.float64).points)
    assert np.abs(small * 4.0 - big).max() < 1e-9


def test_caudal_and_dorsal_fins_have_the_species_area():
    """Requirement: a caudal fin and a dorsal fin, sized from the species table (area in L²)."""
    L = 0.5
    tpl = fish_template(20, fin_names=("caudal", "dorsal"), fin_position=(1.0, 0.45), fin_area=(0.03, 0.006),
                        fin_span=(0.26, 0.06))
    p = np.asarray(fish_polydata(tpl, straight_backbone(20, L)[None], L, dtype=np.float64).points)
    fin = tpl.part == FIN
    left = fin & (tpl.a > 0)
    caps = [f for f in tpl.faces if left[f].all()]
    areas = {"caudal": 0.0, "dorsal": 0.0}
    for f in caps:
        a = 0.5 * np.linalg.norm(np.cross(p[f[1]] - p[f[0]], p[f[2]] - p[f[0]]))
        areas["caudal" if tpl.s[f].min() > 0.9 else "dorsal"] += a
    assert areas["caudal"] == pytest.approx(0.03 * L * L, rel=1e-6)
    assert areas["dorsal"] == pytest.approx(0.006 * L * L, rel=1e-6)
    # the caudal fin's span is the table's, the dorsal fin stands above the back
    caudal = fin & (tpl.s > 0.9)
    assert np.ptp(p[caudal, 2]) == pytest.approx(0.26 * L, rel=1e-6)
    assert p[fin & (tpl.s < 0.9) & (tpl.b > 0), 2].max() > p[tpl.part != FIN, 2].max()


def test_dead_fish_collapse():
    """Requirement: captured (dead) fish vanish — their surface collapses to a point."""
    n = 10
    tpl = fish_template(n)
    bb = np.stack([bent_backbone(n, seed=1), bent_backbone(n, seed=2)])
    m = fish_polydata(tpl, bb, 0.3, alive=np.array([True, False]), dtype=np.float64)
    p = np.asarray(m.points)
    V = tpl.n_vertices
    assert np.ptp(p[:V], axis=0).max() > 0.01
    assert np.ptp(p[V:], axis=0).max() == 0.0


def test_fixed_connectivity_across_fish():
    """Requirement: all fish share one connectivity (copies of the template offset by V per fish)."""
    tpl = fish_template(12)
    f = surface_faces(tpl, 3, offset=5).reshape(3, tpl.n_faces, 4)
    assert (f[..., 0] == 3).all()
    assert (f[1, :, 1:] - f[0, :, 1:] == tpl.n_vertices).all()
    assert f[0, :, 1:].min() == 5


def test_bad_backbone_shape_is_one_clear_error():
    """Requirement: bad input gets one clear SchoolError naming the allowed shape."""
    tpl = fish_template(10)
    with pytest.raises(SchoolError, match=r"allowed: \(N, 11, 3\)"):
        fill_surface(tpl, np.zeros((2, 9, 3)), 0.3, True, np.zeros((10 ** 4, 3)), np.zeros((10 ** 4, 3)))
