"""GSD trajectories (monostress.trajectory): the frame layout read with gsd.hoomd, the box and the
minimum images as freud sees them, the round trip to Frames, a writer killed mid-run, appending
after a crash, bad input."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from monostress.errors import InputError
from monostress.sd.cell import cluster_labels, random_configuration
from monostress.sd.frames import Frame
from monostress.sd.lattice import minimum_image, reduce_strain, wrap
from monostress.trajectory import (
    frame_count,
    from_hoomd_positions,
    open_trajectory,
    read_frame,
    read_trajectory,
    to_hoomd_positions,
    trajectory_path,
)

gsd_hoomd = pytest.importorskip("gsd.hoomd")


def synthetic_frames(n=40, c=0.4, k=5, seed=1, tilts=None, contacts_gap=0.3):
    """k frames of a random configuration moved a little each frame, with the close pairs as
    contacts (every other one sticking) and made-up forces."""
    cfg = random_configuration(n, c, seed, gap=0.02, sweeps=20)
    rng = np.random.default_rng(seed)
    pos, angle = cfg.pos.copy(), rng.uniform(-10, 10, n)
    out = []
    for s in range(k):
        strain = 0.37 * s - 0.2 if tilts is None else float(tilts[s])
        tilt = reduce_strain(strain)
        pos = wrap(pos + rng.normal(0, 0.003, pos.shape), cfg.L, tilt)
        i, j = np.triu_indices(n, 1)
        d = minimum_image(pos[j] - pos[i], cfg.L, tilt)
        on = np.hypot(d[:, 0], d[:, 1]) - 2 < contacts_gap
        m = int(on.sum())
        out.append(Frame(step=10 * s, strain=strain, box=cfg.L, tilt=tilt, pos=pos.copy(), angle=angle + s,
                         eta=2.0 + s, n1=-0.1 * s, n2=-0.3, contact_i=i[on].astype(np.int64),
                         contact_j=j[on].astype(np.int64), lam=rng.exponential(3.0, m), t=rng.normal(0, 1, m),
                         sticking=np.arange(m) % 2 == 0))
    return out


def write(path, frames, **kw):
    with open_trajectory(path, **kw) as sink:
        for f in frames:
            sink(f)
    return path


def assert_same_frame(a: Frame, b: Frame, pos_tol):
    assert (a.step, a.strain, a.box, a.tilt, a.eta, a.n1, a.n2) == (b.step, b.strain, b.box, b.tilt, b.eta, b.n1,
                                                                      b.n2)
    d = minimum_image(a.pos - b.pos, a.box, a.tilt)      # the same point of the cell, to precision
    assert np.max(np.abs(d)) < pos_tol * a.box
    assert np.all((b.pos >= 0) & (b.pos < b.box))
    np.testing.assert_allclose(np.cos(a.angle), np.cos(b.angle), atol=1e-6)
    np.testing.assert_allclose(np.sin(a.angle), np.sin(b.angle), atol=1e-6)
    assert np.all((b.angle > -math.pi - 1e-12) & (b.angle <= math.pi + 1e-12))
    for name in ("contact_i", "contact_j", "lam", "t", "sticking"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert b.contact_i.dtype.kind == "i" and b.sticking.dtype == bool


@pytest.mark.parametrize("precision, tol", [("single", 3e-7), ("double", 1e-14)])
def test_round_trip(tmp_path, precision, tol):
    frames = synthetic_frames()
    path = write(tmp_path / "t.gsd", frames, precision=precision)
    back = list(read_trajectory(path))
    assert len(back) == len(frames) == frame_count(path)
    for a, b in zip(frames, back):
        assert_same_frame(a, b, tol)
    assert_same_frame(frames[3], read_frame(path, 3), tol)
    assert_same_frame(frames[-1], read_frame(path, -1), tol)
    assert [f.step for f in read_trajectory(path, 1, None, 2)] == [10, 30]


def test_a_frame_without_contacts_and_the_frame_layout(tmp_path):
    frames = synthetic_frames(k=4)
    empty = frames[2]
    frames[2] = Frame(**{**empty.__dict__, "contact_i": np.zeros(0, np.int64), "contact_j": np.zeros(0, np.int64),
                         "lam": np.zeros(0), "t": np.zeros(0), "sticking": np.zeros(0, bool)})
    path = write(tmp_path / "t.gsd", frames)
    with gsd_hoomd.open(path, "r") as traj:
        assert len(traj) == 4
        for f, g in zip(frames, traj):
            n, m = len(f.pos), len(f.lam)
            assert g.configuration.dimensions == 2 and g.configuration.step == f.step
            np.testing.assert_allclose(g.configuration.box, [f.box, f.box, 0, f.tilt, 0, 0], rtol=1e-7)
            p = g.particles
            assert p.N == n and p.types == ["sphere"] and p.position.shape == (n, 3)
            assert np.all(p.position[:, 2] == 0) and p.position.dtype == np.float32
            L, xy = (float(v) for v in g.configuration.box[[0, 3]])
            fy = (p.position[:, 1].astype(float) + L / 2) / L
            fx = (p.position[:, 0].astype(float) - xy * p.position[:, 1] + L / 2) / L
            assert np.all((fx >= 0) & (fx < 1) & (fy >= 0) & (fy < 1))     # inside HOOMD's box
            np.testing.assert_allclose(np.linalg.norm(p.orientation, axis=1), 1, rtol=1e-6)
            np.testing.assert_allclose(p.orientation[:, [1, 2]], 0)
            np.testing.assert_array_equal(p.diameter, 2.0)
            assert g.bonds.N == m and g.bonds.types == ["sticking", "sliding"]
            np.testing.assert_array_equal(g.bonds.group, np.stack([f.contact_i, f.contact_j], 1).reshape(m, 2))
            np.testing.assert_array_equal(g.bonds.typeid, np.where(f.sticking, 0, 1))
            np.testing.assert_array_equal(g.log["bonds/lam"], f.lam)
            np.testing.assert_array_equal(g.log["particles/cluster"], cluster_labels(f.pos, f.box, f.tilt, 0.1))
            counts = np.bincount(f.contact_i, minlength=n) + np.bincount(f.contact_j, minlength=n)
            np.testing.assert_array_equal(g.log["particles/contacts"], counts)
            assert g.log["particles/cluster"].dtype == np.int32
            for name in ("strain", "tilt", "box", "eta", "n1", "n2"):
                assert g.log[f"sd/{name}"].shape == (1,) and g.log[f"sd/{name}"][0] == getattr(f, name)
    assert read_frame(path, 2).lam.shape == (0,)
    log = gsd_hoomd.read_log(path, scalar_only=True)
    np.testing.assert_array_equal(log["log/sd/eta"], [f.eta for f in frames])
    np.testing.assert_array_equal(log["configuration/step"], [f.step for f in frames])


def lattice_coefficients(v, L, gamma):
    """v (..., 2) in the basis b1 = (L, 0), b2 = (gamma L, L)."""
    m2 = v[..., 1] / L
    return (v[..., 0] - gamma * L * m2) / L, m2


@pytest.mark.parametrize("tilt", [0.0, 0.3, -0.45])
def test_freud_reads_the_box_and_agrees_on_minimum_images(tmp_path, tilt):
    freud = pytest.importorskip("freud")
    n = 60
    frames = synthetic_frames(n=n, c=0.3, k=1, tilts=[tilt], seed=4)
    f = frames[0]
    path = write(tmp_path / "t.gsd", frames)
    with gsd_hoomd.open(path, "r") as traj:
        g = traj[0]
    box = freud.box.Box.from_box(g.configuration.box, dimensions=2)
    L = f.box
    assert box.is2D and box.Lx == pytest.approx(L, rel=1e-7) and box.xy == pytest.approx(tilt, abs=1e-7)
    # HOOMD's (and freud's) box vectors are exactly the Lees-Edwards lattice b1 = (L, 0), b2 = (tilt L, L)
    mat = box.to_matrix()
    np.testing.assert_allclose(mat[:2, 0], [L, 0], rtol=1e-6)
    np.testing.assert_allclose(mat[:2, 1], [tilt * L, L], rtol=1e-6, atol=1e-5)
    # every position is inside freud's box: no image shift needed
    np.testing.assert_array_equal(box.get_images(g.particles.position), 0)
    i, j = np.triu_indices(n, 1)
    fd = box.compute_distances(g.particles.position[i], g.particles.position[j])
    mv = minimum_image(f.pos[j] - f.pos[i], L, tilt)
    md = np.hypot(mv[:, 0], mv[:, 1])
    # monostress's minimum image is the nearest one below L (1 - |tilt|)/2 (sd/lattice.py), freud's
    # wrap into the tilted box likewise: there the distances agree for all pairs
    near = md < 0.5 * L * (1 - abs(tilt))
    assert near.sum() > 0.2 * len(md)
    np.testing.assert_allclose(fd[near], md[near], rtol=0, atol=2e-5 * L)
    # beyond, both are images of the same separation (they differ by a lattice vector): freud
    # wraps into the parallelogram, monostress into the square
    fv = box.wrap(g.particles.position[j] - g.particles.position[i])[:, :2].astype(float)
    c1, c2 = lattice_coefficients(fv - mv, L, tilt)
    np.testing.assert_allclose(c1, np.round(c1), atol=1e-5)
    np.testing.assert_allclose(c2, np.round(c2), atol=1e-5)
    # freud's neighbour query (all images within r_max) finds exactly the close pairs of monostress
    r_max = 0.45 * L * (1 - abs(tilt))
    nl = freud.locality.AABBQuery(box, g.particles.position).query(
        g.particles.position, {"r_max": r_max, "exclude_ii": True}).toNeighborList()
    qi, pj = nl.query_point_indices, nl.point_indices
    keep = qi < pj
    pairs = dict(zip(zip(qi[keep].tolist(), pj[keep].tolist()), nl.distances[keep]))
    want = {(int(a), int(b)): d for a, b, d in zip(i, j, md) if d < r_max}
    assert set(pairs) == set(want)
    np.testing.assert_allclose([pairs[k] for k in want], list(want.values()), atol=2e-5 * L)


def test_positions_convert_both_ways_at_the_faces():
    L, tilt = 10.0, -0.45
    # points on and next to the cell's faces and corners
    edge = np.array([[0.0, 0.0], [L * (1 - 1e-16), 0.0], [0.0, L * (1 - 1e-16)], [5.0, 9.999999999],
                     [9.9999999, 5.0], [1e-12, 1e-12], [5.0, 5.0]])
    for dtype, tol in ((np.float32, 1e-6), (np.float64, 1e-14)):
        h = to_hoomd_positions(edge, L, tilt, dtype)
        Lb, gb = float(dtype(L)), float(dtype(tilt))
        y, x = h[:, 1].astype(float), h[:, 0].astype(float)
        assert np.all((y >= -Lb / 2) & (y < Lb / 2))
        assert np.all((x - gb * y >= -Lb / 2) & (x - gb * y < Lb / 2))
        back = from_hoomd_positions(h, L, tilt)
        d = minimum_image(back - wrap(edge, L, tilt), L, tilt)
        assert np.max(np.abs(d)) < tol * L


def test_a_simulation_writes_a_trajectory(tmp_path):
    from monostress.runcontext import RunContext
    from monostress.sd.simulate import simulate

    path = tmp_path / "sim.gsd"
    kept = []
    with open_trajectory(path) as sink:
        def both(frame):
            kept.append(frame)
            sink(frame)
        simulate(0.5, 1e-2, 10.0, 9, 0.5, 1, discard=0.0, block=0.25,
                 ctx=RunContext(trajectory=both, trajectory_every=10))
    back = list(read_trajectory(path))
    assert len(back) == len(kept) >= 4
    for a, b in zip(kept, back):
        assert_same_frame(a, b, 3e-7)
    assert any(len(f.lam) for f in back)


WRITER = """
import sys, time
sys.path.insert(0, {root!r})
from tests.test_trajectory import synthetic_frames
from monostress.trajectory import open_trajectory
frames = synthetic_frames(k=40)
sink = open_trajectory({path!r})
for k, f in enumerate(frames):
    sink(f)
    print(k, flush=True)
    time.sleep(0.05)
time.sleep(60)
"""


def test_a_killed_writer_leaves_every_frame_written(tmp_path):
    path = tmp_path / "killed.gsd"
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    proc = subprocess.Popen([sys.executable, "-c", WRITER.format(root=root, path=str(path))],
                            stdout=subprocess.PIPE, text=True)
    try:
        done = -1
        deadline = time.time() + 60
        while done < 6 and time.time() < deadline:
            done = int(proc.stdout.readline())
        os.kill(proc.pid, signal.SIGKILL)       # mid-run: no close, no flush at exit
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert done >= 6
    back = list(read_trajectory(path))
    assert len(back) >= done + 1                # every frame the sink had returned from
    for a, b in zip(synthetic_frames(k=40), back):
        assert_same_frame(a, b, 3e-7)


def test_append_continues_a_file_and_skips_frames_already_written(tmp_path):
    frames = synthetic_frames(k=6)
    path = write(tmp_path / "a.gsd", frames[:4])
    with open_trajectory(path, "a") as sink:     # a run resumed from the checkpoint at frame 2
        for f in frames[2:]:
            sink(f)
        assert sink.written == 2 and len(sink) == 6
    assert [f.step for f in read_trajectory(path)] == [f.step for f in frames]
    write(tmp_path / "new.gsd", frames[:2], mode="a")           # "a" also creates
    assert frame_count(tmp_path / "new.gsd") == 2


def test_bad_input(tmp_path):
    with pytest.raises(InputError, match="mode"):
        open_trajectory(tmp_path / "x.gsd", "r")
    with pytest.raises(InputError, match="precision"):
        open_trajectory(tmp_path / "x.gsd", precision="half")
    with pytest.raises(InputError, match="flush_seconds"):
        open_trajectory(tmp_path / "x.gsd", flush_seconds=float("nan"))
    with pytest.raises(InputError, match="no such file"):
        read_frame(tmp_path / "none.gsd", 0)
    (tmp_path / "junk.gsd").write_bytes(b"not a gsd file at all" * 10)
    with pytest.raises(InputError, match="not a readable GSD file"):
        list(read_trajectory(tmp_path / "junk.gsd"))
    path = write(tmp_path / "t.gsd", synthetic_frames(k=2))
    with pytest.raises(InputError, match="out of range"):
        read_frame(path, 2)
    with pytest.raises(FileExistsError):
        open_trajectory(path, "x")
    sink = open_trajectory(tmp_path / "c.gsd")
    sink.close()
    with pytest.raises(ValueError, match="closed"):
        sink(synthetic_frames(k=1)[0])


def test_size_per_frame_is_as_documented(tmp_path):
    frames = synthetic_frames(n=256, c=0.5, k=6, contacts_gap=0.2)
    path = write(tmp_path / "s.gsd", frames)
    one = write(tmp_path / "one.gsd", frames[:1])
    per = (os.path.getsize(path) - os.path.getsize(one)) / 5
    m = np.mean([len(f.lam) for f in frames[1:]])
    # 28 N (position, orientation) + 8 N (cluster, contacts) + 28 M + chunk index and scalars
    assert 36 * 256 + 28 * m < per < 36 * 256 + 28 * m + 1500


def test_flush_seconds_buffers_frames_until_close(tmp_path):
    frames = synthetic_frames(k=5)
    path = tmp_path / "b.gsd"
    with open_trajectory(path, flush_seconds=3600) as sink:
        for f in frames:
            sink(f)
    assert [f.step for f in read_trajectory(path)] == [f.step for f in frames]


def test_trajectory_path():
    assert trajectory_path("st", "abc").as_posix() == "st/trajectories/sd/abc.gsd"


def test_a_sweep_writes_a_trajectory_beside_each_run(tmp_path, cli):
    """``monostress sweep --trajectory-every K``: every run's GSD in the store, K steps apart plus
    the last step; the run ids and numbers are those of a sweep without it."""
    cfg = tmp_path / "t.toml"
    cfg.write_text('kind = "sd"\nname = "traj"\n[axes]\nc = 0.3\nzeta = 1e-2\nnu = 0.0\nn = 4\nstrain = 0.2\n'
                   'seed = [1, 2]\n[settings]\ndiscard = 0.0\nblock = 0.1\n')
    code, out, err = cli("sweep", cfg, "--store", tmp_path / "s", "-j", "1", "--no-progress", "--trajectory-every", 5)
    assert code == 0, err
    plain = tmp_path / "plain"
    assert cli("sweep", cfg, "--store", plain, "-j", "1", "--no-progress")[0] == 0
    from monostress.study import RunStore
    a, b = RunStore(tmp_path / "s").read_runs("sd"), RunStore(plain).read_runs("sd")
    assert sorted(a["prov.run_id"]) == sorted(b["prov.run_id"])
    key = "result.eta"
    assert dict(zip(a["prov.run_id"], a[key])) == dict(zip(b["prov.run_id"], b[key]))
    files = sorted((tmp_path / "s" / "trajectories" / "sd").glob("*.gsd"))
    assert [f.stem for f in files] == sorted(a["prov.run_id"])
    assert all(frame_count(f) == 5 for f in files)      # steps 0, 5, 10, 15 and the last (19)
