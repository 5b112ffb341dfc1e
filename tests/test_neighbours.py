"""Neighbour search against the brute-force oracle (issue 4, acceptance: "Neighbour search
matches a brute-force oracle exactly on random inputs (hypothesis), including a blind sector
and overflowing buffers")."""

import numpy as np
from hypothesis import given, settings, strategies as st

from behaviours.neighbours import brute_force, neighbours


def rows(nl):
    return [nl.index[i, : nl.count[i]].tolist() for i in range(nl.index.shape[0])]


@st.composite
def clouds(draw):
    n = draw(st.integers(0, 60))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    spread = draw(st.sampled_from([0.5, 3.0, 20.0]))
    flat = draw(st.booleans())
    pos = rng.uniform(-spread, spread, (n, 3))
    if flat:  # a disc: one cell thick, many ties of z
        pos[:, 2] = 0.0
    if n > 3 and draw(st.booleans()):  # duplicated points: exact distance ties
        pos[n // 2] = pos[0]
    head = rng.standard_normal((n, 3))
    head /= np.maximum(np.linalg.norm(head, axis=1, keepdims=True), 1e-12)
    radius = draw(st.floats(0.05, 8.0))
    fov = draw(st.sampled_from([360.0, 300.0, 270.0, 180.0, 90.0]))
    return pos, head, radius, fov


@settings(max_examples=120, deadline=None)
@given(clouds(), st.integers(1, 6))
def test_fixed_radius_matches_oracle_with_blind_sector_and_overflow(cloud, k_max):
    """Every visible neighbour within the radius, nearest first, with a buffer of k_max
    far below the real counts, so that it must grow (no neighbour dropped)."""
    pos, head, radius, fov = cloud
    nl = neighbours(pos, radius, head, fov, k_max=k_max)
    want = brute_force(pos, radius, head, fov)
    assert rows(nl) == want
    assert nl.k_max >= max([len(w) for w in want] + [0])


@settings(max_examples=80, deadline=None)
@given(clouds(), st.integers(1, 8))
def test_k_nearest_matches_oracle(cloud, k):
    pos, head, radius, fov = cloud
    nl = neighbours(pos, radius, head, fov, k_nearest=k)
    assert rows(nl) == brute_force(pos, radius, head, fov, k_nearest=k)


@settings(max_examples=40, deadline=None)
@given(clouds(), st.integers(0, 30), st.integers(0, 2**32 - 1))
def test_separate_sources_match_oracle(cloud, m, seed):
    """Queries against another set of points (predators seeing prey); a point is never skipped as 'self'."""
    pos, head, radius, fov = cloud
    src = np.random.default_rng(seed).uniform(-3, 3, (m, 3))
    nl = neighbours(pos, radius, head, fov, k_max=2, sources=src)
    assert rows(nl) == brute_force(pos, radius, head, fov, sources=src)


def test_buffer_grows_for_a_dense_clump():
    """200 points inside one radius: every row holds all 199 others although k_max = 4."""
    rng = np.random.default_rng(3)
    pos = rng.uniform(-0.1, 0.1, (200, 3))
    nl = neighbours(pos, 1.0, k_max=4)
    assert (nl.count == 199).all() and nl.k_max >= 199


def test_blind_sector_hides_the_fish_behind():
    """A fish facing +x with a 270° field of view does not see one straight behind it,
    but does see one at its side (Couzin et al. 2002, J Theor Biol 218:1: blind sector 360° − α)."""
    pos = np.array([[0.0, 0, 0], [-1.0, 0, 0], [0.0, 1.0, 0]])
    head = np.array([[1.0, 0, 0], [1.0, 0, 0], [1.0, 0, 0]])
    nl = neighbours(pos, 2.0, head, 270.0)
    assert rows(nl)[0] == [2]


def test_far_sparse_cloud_keeps_memory_linear():
    """Points spread over 1e6 radii still work (the grid coarsens instead of allocating 1e18 cells)."""
    rng = np.random.default_rng(0)
    pos = rng.uniform(-1e6, 1e6, (500, 3))
    pos[1] = pos[0] + [0.5, 0, 0]
    nl = neighbours(pos, 1.0)
    assert rows(nl) == brute_force(pos, 1.0)
