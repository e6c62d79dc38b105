"""The cluster statistics every SD run stores (docs/sd.md §5): the largest cluster and the
spanning indicator at each saved step, their block means, and the cluster-size histogram of the
averaging window, each against a recount from the run's trajectory frames at the same steps
with monostress.sd.clusters (the same configurations, counted a second way)."""

import pytest

from monostress.runcontext import RunContext
from monostress.sd import clusters
from monostress.sd import simulate as sim


@pytest.fixture(scope="module")
def run():
    frames = []
    out = sim.simulate(c=0.55, zeta=1e-2, nu=0.0, n=16, strain=1.0, seed=2, discard=0.2, block=0.3, save_every=5,
                       ctx=RunContext(trajectory=frames.append, trajectory_every=5))
    return out, frames


def test_saved_steps_carry_the_largest_cluster_and_the_spanning_flag(run):
    out, frames = run
    by_step = {f.step: f for f in frames}
    assert len(out.series) == 20
    for row in out.series.itertuples():
        f = by_step[row.step]
        st = clusters.frame_statistics(f.pos, f.box, f.tilt)
        assert row.largest == st["largest_fraction"] and row.spans == st["spans"]
    assert out.series["largest"].max() > 2 / 16        # some cluster of three or more: not a vacuous check


def test_the_size_histogram_counts_the_window_frames(run):
    out, frames = run
    window = [f for f in frames if 0.2 - 1e-9 <= f.strain < 0.8 - 1e-9]      # discard 0.2, two blocks of 0.3
    assert len(window) == 12
    m, _, counts = clusters.size_distribution([clusters.labels(f.pos, f.box, f.tilt) for f in window])
    want = {int(a): int(b) for a, b in zip(m, counts) if b}
    t = out.cluster_sizes
    assert dict(zip(t["m"], t["clusters"])) == want
    assert set(t["frames"]) == {12} and set(t["spheres"]) == {16 * 12}
    assert int((t["m"] * t["clusters"]).sum()) == 16 * 12                       # every sphere once per frame


def test_block_means_and_summary(run):
    out, _ = run
    s, b = out.summary, out.blocks
    for q, col in (("largest", "largest"), ("spanning", "spans")):
        rows = out.series[(out.series["strain"] >= 0.2 - 1e-9) & (out.series["strain"] < 0.8 - 1e-9)]
        first = rows[rows["strain"] < 0.5 - 1e-9][col].mean()
        assert b[q].iloc[0] == pytest.approx(first, rel=1e-14)
        assert s[f"{q}_mean"] == pytest.approx(b[q].mean(), rel=1e-14)
    assert 0.0 <= s["spanning_mean"] <= 1.0 and 0.0 < s["largest_mean"] <= 1.0
