"""monostress.sd.clusters: cluster sizes, n_m, the largest cluster and spanning clusters, against
a brute-force count over an explicit 5 x 5 block of lattice images (plain numpy and a Python
union-find, nothing of the package but the positions) and on hand-made chains and rings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from monostress.sd import cell
from monostress.sd import clusters as cl

GAP = 0.1
M = 2                      # images m1, m2 = -2..2: the 5 x 5 block


# --------------------------------------------------------------------------------------------
# Brute force


class UnionFind:
    def __init__(self, n):
        self.p = list(range(n))

    def find(self, a):
        while self.p[a] != a:
            self.p[a] = self.p[self.p[a]]
            a = self.p[a]
        return a

    def union(self, a, b):
        ra, rb = self.find(a), self.find(b)
        if ra != rb:
            self.p[max(ra, rb)] = min(ra, rb)


def lattice_vector(m1, m2, L, gamma):
    return np.array([(m1 + gamma * m2) * L, m2 * L])


def brute_pairs(pos, L, gamma):
    """(a, b, m1, m2) for every sphere pair and image of the 5 x 5 block with centre distance < 2 + GAP."""
    out = []
    for a in range(len(pos)):
        for b in range(len(pos)):
            for m1 in range(-M, M + 1):
                for m2 in range(-M, M + 1):
                    if a == b and m1 == 0 and m2 == 0:
                        continue
                    d = pos[b] + lattice_vector(m1, m2, L, gamma) - pos[a]
                    if math.hypot(d[0], d[1]) < 2.0 + GAP:
                        out.append((a, b, m1, m2))
    return out


def brute_clusters(pos, L, gamma):
    """(labels numbered by lowest member, spans per cluster: (spans, b1, b2, rank)).

    Spanning from the covering graph: copies (a, K) of every sphere for the 25 images K of the
    block, joined when their spheres are joined through the image that links those copies; a
    cluster wraps by K when a sphere's copy at 0 is connected to its copy at K."""
    n = len(pos)
    pairs = brute_pairs(pos, L, gamma)
    uf = UnionFind(n)
    for a, b, _, _ in pairs:
        uf.union(a, b)
    roots = [uf.find(a) for a in range(n)]
    order = sorted(set(roots))            # the root is the lowest member
    labels = np.array([order.index(r) for r in roots])
    ks = [(k1, k2) for k1 in range(-M, M + 1) for k2 in range(-M, M + 1)]
    idx = {k: q for q, k in enumerate(ks)}
    cover = UnionFind(n * len(ks))
    for a, b, m1, m2 in pairs:
        for k in ks:
            k2 = (k[0] + m1, k[1] + m2)
            if k2 in idx:
                cover.union(a * len(ks) + idx[k], b * len(ks) + idx[k2])
    spans = []
    for c in range(len(order)):
        found = set()
        for a in np.flatnonzero(labels == c):
            home = cover.find(a * len(ks) + idx[(0, 0)])
            found |= {k for k in ks if k != (0, 0) and cover.find(a * len(ks) + idx[k]) == home}
        rank = int(np.linalg.matrix_rank(np.array(sorted(found)))) if found else 0
        spans.append((bool(found), any(k[0] != 0 for k in found), any(k[1] != 0 for k in found), rank))
    return labels, spans


def random_cell(n, c, seed):
    """Uniform random centres in the cell of n spheres at nominal area fraction c (overlaps
    allowed: clusters do not care; c near 1 puts random discs near their percolation threshold)."""
    L = math.sqrt(n * math.pi / c)
    return np.random.default_rng(seed).uniform(0.0, L, (n, 2)), L


CASES = [(n, c, seed, gamma) for n, c in ((6, 0.7), (10, 0.9), (16, 0.8), (20, 1.05))
         for seed in (1, 2, 3) for gamma in (0.0, 0.3, -0.45, 0.49)]


def test_against_the_brute_force_count_including_clusters_wrapping_the_sheared_boundary():
    wrapped_sheared = nonspanning = rank2 = 0
    for n, c, seed, gamma in CASES:
        pos, L = random_cell(n, c, seed)
        lab, spans = brute_clusters(pos, L, gamma)
        got = cl.labels(pos, L, gamma, GAP)
        np.testing.assert_array_equal(got, lab, err_msg=f"{n, c, seed, gamma}")
        np.testing.assert_array_equal(cl.cluster_sizes(got), np.bincount(lab))
        assert cl.largest_fraction(got) == np.bincount(lab).max() / n
        t = cl.spanning(pos, L, gamma, GAP)
        assert list(t["cluster"]) == list(range(lab.max() + 1))
        assert list(t["size"]) == list(np.bincount(lab))
        for row, (s, b1, b2, rank) in zip(t.itertuples(), spans):
            assert (row.spans, row.b1, row.b2, row.rank) == (s, b1, b2, rank), (n, c, seed, gamma, row)
            wrapped_sheared += bool(gamma != 0.0 and row.b2)
            nonspanning += (not row.spans) and row.size > 1
            rank2 += row.rank == 2
    # the sample exercises every case: wraps across the sheared boundary, non-wrapping clusters, both
    assert wrapped_sheared >= 5 and nonspanning >= 5 and rank2 >= 2


@pytest.mark.parametrize("gamma", [0.0, 0.3, -0.5])
def test_labels_equal_cell_cluster_labels_where_the_nearest_image_is_exact(gamma):
    conf = cell.random_configuration(64, 0.5, seed=4)       # L = 20 > 2 (2.1) / (1 - 1/2)
    pos = cell.wrap(conf.pos + np.random.default_rng(0).normal(0, 0.3, conf.pos.shape), conf.L, gamma)
    np.testing.assert_array_equal(cl.labels(pos, conf.L, gamma), cell.cluster_labels(pos, conf.L, gamma, GAP))


def test_size_distribution_is_per_sphere_and_gives_the_papers_mean_cluster_size():
    lab = np.array([0, 0, 1, 2, 2, 2, 3, 4])              # sizes 2, 1, 3, 1, 1
    m, nm, counts = cl.size_distribution(lab)
    assert list(m) == [1, 2, 3] and list(counts) == [3, 1, 1]
    np.testing.assert_allclose(nm, [3 / 8, 1 / 8, 1 / 8])
    assert np.sum(m * nm) == pytest.approx(1.0)
    assert 1.0 / nm.sum() == pytest.approx(8 / 5)          # eq. 3.3: N / N_c
    # two frames pooled: counts added, over the 8 + 4 spheres
    m2, nm2, c2 = cl.size_distribution([lab, np.array([0, 0, 0, 0])])
    assert list(m2) == [1, 2, 3, 4] and list(c2) == [3, 1, 1, 1]
    np.testing.assert_allclose(nm2, np.array([3, 1, 1, 1]) / 12)
    assert 1.0 / nm2.sum() == pytest.approx(12 / 6)


# --------------------------------------------------------------------------------------------
# Hand-made configurations


def only(t):
    assert len(t) == 1
    return t.iloc[0]


def test_a_straight_chain_of_touching_spheres_along_x_spans_b1():
    L = 10.0
    pos = np.array([[0.5 + 2.0 * k, 5.0] for k in range(5)])      # the fifth touches the first's image
    r = only(cl.spanning(pos, L, 0.0))
    assert (r["size"], r["spans"], r["b1"], r["b2"], r["rank"], r["windings"]) == (5, True, True, False, 1, "(1,0)")
    r = only(cl.spanning(pos, L, 0.3))                              # a chain along x ignores the tilt
    assert (r["spans"], r["b1"], r["b2"]) == (True, True, False)


def tilted_chain(L=10.0, gamma=0.3, k=5):
    step = np.array([gamma * L / k, L / k])                         # (0.6, 2.0): distance 2.088 < 2.1
    return np.array([[2.0, 1.0] + q * step for q in range(k)]), L


def test_a_chain_along_y_closes_across_the_sheared_boundary_only_when_tilted_with_the_shear():
    pos, L = tilted_chain()
    assert np.hypot(*(pos[1] - pos[0])) < 2.1
    r = only(cl.spanning(pos, L, 0.3))
    assert (r["spans"], r["b1"], r["b2"], r["rank"], r["windings"]) == (True, False, True, 1, "(0,1)")
    # the same chain in the unsheared cell, or sheared the other way: its ends do not meet
    for gamma in (0.0, -0.3):
        r = only(cl.spanning(pos, L, gamma))
        assert (r["size"], r["spans"], r["b1"], r["b2"], r["rank"]) == (5, False, False, False, 0)
    # an untilted vertical chain in the sheared cell does not close either
    straight = np.array([[2.0, 1.0 + 2.0 * q] for q in range(5)])
    r = only(cl.spanning(straight, L, 0.3))
    assert (r["spans"], r["size"]) == (False, 5)


def test_a_vertical_chain_spans_the_unsheared_cell_but_not_the_sheared_one():
    L = 10.0
    straight = np.array([[2.0, 1.0 + 2.0 * q] for q in range(5)])
    assert only(cl.spanning(straight, L, 0.0))["windings"] == "(0,1)"
    assert not only(cl.spanning(straight, L, 0.3))["spans"]


def test_a_long_chain_that_stops_short_does_not_span():
    L = 20.0
    pos = np.array([[0.5 + 2.0 * k, 3.0] for k in range(9)])       # 16.5 -> 20.5: a gap of 2
    for gamma in (0.0, 0.3):
        r = only(cl.spanning(pos, L, gamma))
        assert (r["size"], r["spans"], r["rank"]) == (9, False, 0)
    assert cl.largest_fraction(cl.labels(pos, L, 0.0)) == 1.0


@pytest.mark.parametrize("centre", [(6.0, 6.0), (0.0, 0.0), (11.5, 0.3)])
def test_a_ring_that_closes_on_itself_does_not_span(centre):
    L, gamma = 12.0, 0.3
    ang = np.arange(6) * math.pi / 3
    pos = cell.wrap(np.array(centre) + 2.02 * np.stack([np.cos(ang), np.sin(ang)], axis=1), L, gamma)
    i, j, _ = cl.bonds(pos, L, gamma)
    assert len(i) == 6                                              # a closed ring of six joins
    r = only(cl.spanning(pos, L, gamma))
    assert (r["size"], r["spans"], r["rank"], r["windings"]) == (6, False, 0, "")


def test_a_cross_of_two_chains_wraps_both_ways_and_a_lone_sphere_is_its_own_cluster():
    L = 10.0
    row = [[0.5 + 2.0 * k, 5.0] for k in range(5)]
    col = [[4.5, (5.0 + 2.0 * q) % L] for q in range(1, 5)]        # through the row's sphere at x = 4.5
    pos = np.array(row + col + [[8.0, 1.5]])
    t = cl.spanning(pos, L, 0.0)
    assert list(t["size"]) == [9, 1]
    assert (t["spans"][0], t["b1"][0], t["b2"][0], t["rank"][0]) == (True, True, True, 2)
    assert t["windings"][0] == "(0,1);(1,0)"
    assert not t["spans"][1]
    st = cl.frame_statistics(pos, L, 0.0)
    assert (st["clusters"], st["mean_size"], st["spans"], st["spanning_fraction"]) == (2, 5.0, 1.0, 0.9)


def test_a_sphere_joined_to_its_own_image_spans_alone():
    # a cell narrower than the cut-off: find_pairs returns the sphere with its own images
    r = only(cl.spanning(np.array([[1.0, 1.0]]), 2.05, 0.0))
    assert (r["size"], r["spans"], r["rank"]) == (1, True, 2)
