"""Pictures and movies of SD frames (monostress.show) and ``monostress show`` (monostress.cli.show):
a small hand-made frame, the drawn discs and contact lines counted, the picture not blank, the
line widths ordered by the normal force, movies, the command and its one-line errors."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from monostress.cli.show import show as show_command
from monostress.sd.frames import Frame
from monostress.show import (
    CLUSTER_COLOURS,
    MAX_WIDTH,
    MIN_WIDTH,
    SINGLE_COLOUR,
    draw,
    force_scale,
    movie,
    save,
)
from monostress.trajectory import open_trajectory, trajectory_path

L = 12.0


def small_frame(tilt=0.25, step=40):
    """Seven spheres: a touching pair in the middle (sticking contact), a pair through the left/right
    boundary (sliding contact), a pair through the top/bottom boundary, where x jumps by tilt L
    (sticking), and one sphere alone."""
    pos = np.array([[5.0, 6.0], [7.02, 6.0],                     # 0-1 inside
                    [0.4, 2.0], [L - 1.62, 2.0],                 # 2-3 through x = 0 / L
                    [6.5, L - 0.5], [6.5 - tilt * L, 1.52],      # 4-5 through y = L / 0 (sheared image)
                    [9.0, 9.0]])
    pos[:, 0] %= L
    return Frame(step=step, strain=3.0 + tilt, box=L, tilt=tilt, pos=pos, angle=np.linspace(0, 3, 7), eta=4.25,
                 n1=-0.75, n2=-1.5, contact_i=np.array([0, 2, 4]), contact_j=np.array([1, 3, 5]),
                 lam=np.array([2.0, 1.0, 4.0]), t=np.array([0.5, 0.3, -1.0]),
                 sticking=np.array([True, False, True]))


def by_gid(ax):
    return {a.get_gid(): a for a in [*ax.collections, *ax.lines] if a.get_gid()}


def pixels(ax):
    fig = ax.figure
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(int)


def test_discs_and_contact_lines_are_drawn():
    f = small_frame()
    ax = draw(f)
    g = by_gid(ax)
    assert len(g["spheres"].get_offsets()) == 7
    assert len(g["orientation"].get_segments()) == 7
    # one segment per contact, and the far ends of the two contacts through the boundary
    assert len(g["contacts-sticking"].get_segments()) == 2
    assert len(g["contacts-sliding"].get_segments()) == 1
    assert len(g["contacts-sticking-wrapped"].get_segments()) == 1
    assert len(g["contacts-sliding-wrapped"].get_segments()) == 1
    # the contact segments have the contact length (2.02: nearest image across the boundary)
    for gid in ("contacts-sticking", "contacts-sliding", "contacts-sticking-wrapped", "contacts-sliding-wrapped"):
        for s in g[gid].get_segments():
            assert np.hypot(*(s[1] - s[0])) == pytest.approx(2.02, abs=1e-9)
    # images: copies around the cell within the margin, faint
    assert len(g["image-spheres"].get_offsets()) > 7 and g["image-spheres"].get_alpha() < 0.5
    assert len(g["image-contacts"].get_segments()) > 0
    assert "cell" in g and len(g["image-cells"].get_segments()) == len(g["image-cells"].get_segments()) > 0
    # sticking solid, sliding dashed
    assert g["contacts-sticking"].get_linestyle()[0][1] is None
    assert g["contacts-sliding"].get_linestyle()[0][1] is not None
    # the legend names both kinds of contact; the title the strain, eta and N1
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("sticking" in t for t in labels) and any("sliding" in t for t in labels)
    title = ax.get_title()
    assert "3.250" in title and "4.25" in title and "−0.75" in title and "N = 7" in title


def test_without_images_only_the_cell():
    ax = draw(small_frame(), images=False)
    g = by_gid(ax)
    assert "image-spheres" not in g and "image-contacts" not in g and "image-cells" not in g
    assert len(g["spheres"].get_offsets()) == 7
    assert ax.get_xlim()[1] - ax.get_xlim()[0] < L + 2.5


def test_line_width_follows_the_normal_force():
    f = small_frame()
    g = by_gid(draw(f, scale=4.0))
    w_stick = g["contacts-sticking"].get_linewidths()         # lam 2 and 4
    w_slide = g["contacts-sliding"].get_linewidths()          # lam 1
    assert w_stick[1] == pytest.approx(MAX_WIDTH)
    assert w_slide[0] < w_stick[0] < w_stick[1]
    assert w_stick[0] == pytest.approx(MIN_WIDTH + (MAX_WIDTH - MIN_WIDTH) * 0.5)
    assert force_scale([f], q=1.0) == 4.0


def test_clusters_are_coloured_and_the_picture_is_not_blank():
    from matplotlib.colors import to_rgb
    f = small_frame()
    ax = draw(f)
    fc = by_gid(ax)["spheres"].get_facecolors()[:, :3]
    single = np.array(to_rgb(SINGLE_COLOUR))
    np.testing.assert_allclose(fc[6], single, atol=1e-6)                 # alone: grey
    assert not np.allclose(fc[0], single) and np.allclose(fc[0], fc[1])  # a pair: one colour
    assert np.allclose(fc[2], fc[3]) and np.allclose(fc[4], fc[5])       # pairs through the boundary
    assert not np.allclose(fc[0], fc[2]) and not np.allclose(fc[2], fc[4])
    img = pixels(ax)
    assert img.std() > 20                                               # not a blank canvas
    white = np.all(img > 245, axis=-1).mean()
    assert 0.2 < white < 0.95
    for colour in (CLUSTER_COLOURS[0], "#d62728", "#000000"):
        rgb = np.array(to_rgb(colour)) * 255
        assert np.any(np.all(np.abs(img - rgb) < 40, axis=-1)), colour


def test_a_frame_without_contacts_and_one_sphere_cluster_colours():
    f = small_frame()
    f = Frame(**{**f.__dict__, "contact_i": np.zeros(0, int), "contact_j": np.zeros(0, int), "lam": np.zeros(0),
                 "t": np.zeros(0), "sticking": np.zeros(0, bool)})
    g = by_gid(draw(f))
    assert len(g["contacts-sticking"].get_segments()) == 0 and len(g["contacts-sliding"].get_segments()) == 0


def test_save_and_movies(tmp_path):
    frames = [small_frame(tilt, step) for step, tilt in enumerate((-0.5, -0.2, 0.1, 0.4))]
    png = save(frames[0], tmp_path / "one.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    gif = movie(frames, tmp_path / "m.gif", fps=5, progress=False, dpi=40)
    from PIL import Image
    with Image.open(gif) as im:
        assert im.n_frames == 4
    mp4 = movie(frames, tmp_path / "m.mp4", fps=5, progress=False, dpi=40)
    data = mp4.read_bytes()
    assert data[4:8] == b"ftyp" and len(data) > 1000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.gif", "m.mp4", "one.png"]   # no temporaries left
    from monostress.errors import InputError
    with pytest.raises(InputError, match=r"\.mp4 or \.gif"):
        movie(frames, tmp_path / "m.avi", progress=False)
    with pytest.raises(InputError, match="no frames"):
        movie([], tmp_path / "e.gif", progress=False)


@pytest.fixture
def gsd_file(tmp_path):
    path = tmp_path / "run.gsd"
    with open_trajectory(path) as sink:
        for step, tilt in enumerate((-0.3, 0.0, 0.3)):
            sink(small_frame(tilt, 10 * step))
    return path


def run(*args):
    r = CliRunner().invoke(show_command, [str(a) for a in args])
    return r.exit_code, r.stdout, r.stderr


def test_command_draws_a_frame_and_a_movie(gsd_file, tmp_path, monkeypatch):
    code, out, err = run(gsd_file, "--frame", 1, "--out", tmp_path / "snap.png")
    assert code == 0, err
    assert (tmp_path / "snap.png").stat().st_size > 1000 and "wrote" in out
    code, out, err = run(gsd_file, "--movie", tmp_path / "m.gif", "--every", 2, "--dpi", 40, "--no-progress")
    assert code == 0, err
    assert "2 frames of 3" in out
    monkeypatch.chdir(tmp_path)
    code, out, err = run(gsd_file)                                  # the last frame, named after the file
    assert code == 0 and (tmp_path / "run_frame2.png").is_file()


def test_command_finds_a_run_in_the_store(gsd_file, tmp_path):
    store = tmp_path / "store"
    target = trajectory_path(store, "abcdef0123456789", "sd")
    target.parent.mkdir(parents=True)
    target.write_bytes(gsd_file.read_bytes())
    for rid in ("abcdef0123456789", "abcdef"):
        code, out, err = run(rid, "--store", store, "--out", tmp_path / f"{rid}.png")
        assert code == 0, err
        assert (tmp_path / f"{rid}.png").is_file()


@pytest.mark.parametrize("args, message", [
    (["nothere.gsd"], "no such trajectory file"),
    (["0123abcd", "--store", "{store}"], "has no trajectory in the store"),
    (["0123abcd", "--store", "{tmp}/nostore"], "does not exist"),
    (["{gsd}", "--frame", "3"], "out of range"),
    (["{gsd}", "--out", "{tmp}/x.jpg"], "suffix must be .png, .pdf or .svg"),
    (["{gsd}", "--movie", "{tmp}/x.avi"], "suffix must be .mp4 or .gif"),
    (["{gsd}", "--movie", "{tmp}/x.gif", "--frame", "1"], "does not take --frame"),
    (["{gsd}", "--every", "2"], "--every is for --movie"),
    (["{junk}"], "not a readable GSD file"),
])
def test_bad_input_is_one_line_and_exit_2(gsd_file, tmp_path, args, message):
    (tmp_path / "store" / "trajectories" / "sd").mkdir(parents=True)
    (tmp_path / "junk.gsd").write_text("junk" * 40)
    args = [a.format(store=tmp_path / "store", tmp=tmp_path, gsd=gsd_file, junk=tmp_path / "junk.gsd")
            for a in args]
    code, out, err = run(*args)
    assert code == 2
    assert message in err and err.strip().count("\n") == 0, err
    assert not list(tmp_path.glob("x.*"))


def test_neighbouring_clusters_get_different_colours():
    from monostress.show import cluster_colours
    # clusters {0, 1} and {8, 9} prefer the same colour (lowest members 0 and 8, palette of 8)
    labels = np.array([0, 0, 1, 1, 1, 1, 1, 1, 2, 2])
    labels[2:8] = np.arange(1, 7)                                   # six spheres alone
    labels[8:] = 7
    alone = cluster_colours(labels)
    assert alone[0] == alone[8] == CLUSTER_COLOURS[0] and alone[2] == SINGLE_COLOUR
    near = cluster_colours(labels, np.array([[1, 8]]))              # now they come close
    assert near[0] == CLUSTER_COLOURS[0] and near[8] != near[0] and near[8] == near[9]


def test_spheres_coloured_by_their_local_sixfold_order():
    from monostress.sd.structure import local_bond_order
    from monostress.show import ORDER_PALE, order_colours
    f = small_frame()
    ax = draw(f, colour="psi6", contacts=False)
    g = by_gid(ax)
    psi, _ = local_bond_order(f.pos, f.box, f.tilt, 6)
    faces = g["spheres"].get_facecolors()[:, :3]
    np.testing.assert_allclose(faces, order_colours(psi), atol=1e-12)
    # a sphere without neighbours is pale grey; full order is the pure colour of its phase
    np.testing.assert_allclose(order_colours(np.array([0j])), [[ORDER_PALE] * 3])
    pure = order_colours(np.array([1.0, np.exp(1j * np.pi)]))
    assert np.ptp(pure[0]) > 0.9 and not np.allclose(pure[0], pure[1])
    assert len(g["contacts-sticking"].get_segments()) == 0 and len(g["contacts-sliding"].get_segments()) == 0
    assert "ψ6: global" in ax.get_title() and "3 contacts" in ax.get_title()
    from monostress.errors import InputError
    with pytest.raises(InputError, match="colour"):
        draw(f, colour="psi5")


def test_command_colours_by_order(gsd_file, tmp_path):
    from monostress.show import COLOURINGS
    option = next(p for p in show_command.params if p.name == "colour")
    assert tuple(option.type.choices) == COLOURINGS
    code, out, err = run(gsd_file, "--colour", "psi4", "--out", tmp_path / "o.png")
    assert code == 0, err
    assert (tmp_path / "o.png").stat().st_size > 1000
    code, out, err = run(gsd_file, "--colour", "psi5", "--out", tmp_path / "x.png")
    assert code == 2 and not (tmp_path / "x.png").exists()
