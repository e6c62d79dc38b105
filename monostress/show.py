"""Pictures and movies of SD frames (:class:`monostress.sd.frames.Frame`, e.g. read back from a GSD
trajectory by :func:`monostress.trajectory.read_trajectory`): ``monostress show``.

* :func:`draw` -- one frame: the cell (solid square) with its Lees-Edwards images drawn faintly
  around it (the image rows shifted by tilt L, their cell outlines dashed), the spheres coloured
  by cluster (surface gap < 0.1, :func:`monostress.sd.cell.cluster_labels`; single spheres
  grey), each with a tick at its orientation angle, and the contact network: a segment between
  the centres of every force-carrying contact (through the boundary by the nearest image), its
  width proportional to the normal force, sticking contacts solid black, sliding ones dashed red;
  the title gives N, c, the strain, the tilt and the instantaneous eta and N1. With
  ``colour="psi6"`` (or ``"psi4"``) the spheres are coloured by their local bond-orientational
  order instead (:func:`monostress.sd.structure.local_bond_order`): the hue is the orientation
  of the local six-fold (four-fold) order, arg psi_p / p (a cyclic colour map over 60 (90)
  degrees), faded to pale grey as |psi_p| goes to 0, so ordered domains show as patches of one
  colour (:func:`order_colours`).
* :func:`movie` -- every frame drawn in turn into an .mp4 (ffmpeg, the binary of
  ``imageio-ffmpeg``) or a .gif (pillow), with one line-width scale for the whole movie.

Drawing is matplotlib on an explicit Agg canvas (no pyplot, no global backend). The drawn
pieces carry gids, so a test (or a caller restyling them) can find them: ``spheres``,
``image-spheres``, ``orientation``, ``contacts-sticking``, ``contacts-sliding``,
``contacts-sticking-wrapped``, ``contacts-sliding-wrapped`` (the far ends of contacts through the
boundary), ``image-contacts``, ``cell``, ``image-cells``.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from .errors import InputError
from .sd.frames import Frame

#: colours of the clusters of two or more spheres (tab10 without its red, grey and black-ish:
#: red marks sliding contacts, grey single spheres)
CLUSTER_COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf"]
SINGLE_COLOUR = "#c8c8c8"
STICKING_STYLE = {"color": "black", "linestyle": "solid"}
SLIDING_STYLE = {"color": "#d62728", "linestyle": (0, (2.0, 1.2))}
MIN_WIDTH, MAX_WIDTH = 0.6, 4.5          # points: a vanishing and the largest normal force
MOVIE_SUFFIXES = (".mp4", ".gif")
#: what the spheres are coloured by: their cluster, or their local p-fold bond order
COLOURINGS = ("cluster", "psi4", "psi6")
ORDER_CMAP = "hsv"         # cyclic: the orientation arg(psi_p) / p wraps at 2 pi / p
ORDER_PALE = 0.93          # grey level of a sphere without local order (|psi_p| = 0)
RADIUS = 1.0
NEIGHBOUR_GAP = 1.5      # clusters with spheres closer than this gap get different colours
ASPECT = 1.13            # figure height / width: the square axes, the title above, the legend below


def new_axes(size: float = 7.0, dpi: float = 100.0):
    """A figure with one square axes on an Agg canvas, room above for the title and below for
    the legend (fixed positions, so that the frames of a movie line up)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(size, size * ASPECT), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.1, 0.135, 0.86, 0.86 / ASPECT))
    return ax


def force_scale(frames: Iterable[Frame], q: float = 0.99) -> float:
    """A line-width scale for the contact forces of several frames: their q-quantile (so one
    extreme contact does not make every other line hairline thin); 1 if there are none."""
    lam = [np.asarray(f.lam, dtype=float) for f in frames]
    lam = np.concatenate(lam) if lam else np.zeros(0)
    lam = lam[np.isfinite(lam) & (lam > 0)]
    return float(np.quantile(lam, q)) if len(lam) else 1.0


def _widths(lam: np.ndarray, scale: float) -> np.ndarray:
    x = np.clip(np.nan_to_num(np.asarray(lam, dtype=float), nan=0.0) / scale, 0.0, 1.0)
    return MIN_WIDTH + (MAX_WIDTH - MIN_WIDTH) * x


def cluster_colours(labels: np.ndarray, neighbours: np.ndarray | None = None) -> list:
    """A colour per sphere: grey for a sphere alone, else its cluster's colour. A cluster prefers
    the colour keyed by its lowest sphere index (stable from frame to frame of a movie while that
    sphere stays in it); ``neighbours`` (P, 2), pairs of spheres close to each other, make
    clusters that come close get different colours where the palette allows (greedy, in order of
    the lowest sphere index)."""
    n = len(labels)
    k = int(labels.max()) + 1 if n else 0
    size = np.bincount(labels, minlength=k)
    first = np.full(k, n, dtype=np.int64)
    np.minimum.at(first, labels, np.arange(n))
    near: dict[int, set] = {}
    if neighbours is not None and len(neighbours):
        a, b = labels[neighbours[:, 0]], labels[neighbours[:, 1]]
        for x, y in zip(a[a != b].tolist(), b[a != b].tolist()):
            near.setdefault(x, set()).add(y)
            near.setdefault(y, set()).add(x)
    pal = len(CLUSTER_COLOURS)
    colour = {}
    for c in np.flatnonzero(size > 1)[np.argsort(first[size > 1], kind="stable")].tolist():
        taken = {colour[o] for o in near.get(c, ()) if o in colour}
        want = int(first[c]) % pal
        colour[c] = next((x % pal for x in range(want, want + pal) if x % pal not in taken), want)
    return [SINGLE_COLOUR if size[c] == 1 else CLUSTER_COLOURS[colour[c]] for c in labels.tolist()]


def order_colours(psi: np.ndarray) -> np.ndarray:
    """RGB (N, 3) of local orders psi_p (complex): the cyclic map at arg(psi_p) / (2 pi), blended
    with pale grey in proportion 1 - |psi_p|."""
    from matplotlib import colormaps

    psi = np.asarray(psi, dtype=complex)
    phase = (np.angle(psi) / (2.0 * math.pi)) % 1.0
    rgb = colormaps[ORDER_CMAP](phase)[:, :3]
    w = np.clip(np.abs(psi), 0.0, 1.0)[:, None]
    return w * rgb + (1.0 - w) * ORDER_PALE


def _image_shifts(L: float, tilt: float) -> list[tuple[int, int, np.ndarray]]:
    """(m1, m2, shift) of the primary cell and its eight neighbours, m1 b1 + m2 b2."""
    return [(m1, m2, np.array([(m1 + m2 * tilt) * L, m2 * L])) for m2 in (-1, 0, 1) for m1 in (-2, -1, 0, 1, 2)
            if abs(m1 + m2 * tilt) < 1.5]


def draw(frame: Frame, ax=None, images: bool = True, *, scale: float | None = None, margin: float | None = None,
         title: bool = True, legend: bool = True, colour: str = "cluster", contacts: bool = True):
    """Draw one frame on ``ax`` (a new figure on an Agg canvas if None) and return the axes.

    ``images``: also the periodic images within ``margin`` of the cell (default 0.2 L, at least
    3 radii). ``scale``: the normal force drawn at the largest line width (default: the
    frame's 99th percentile). ``colour``: one of :data:`COLOURINGS` (module docstring).
    ``contacts``: draw the contact network (and its legend entries)."""
    from matplotlib.collections import EllipseCollection, LineCollection
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from .sd.cell import cluster_labels, pair_displacements
    from .sd.lattice import minimum_image

    if colour not in COLOURINGS:
        raise InputError(f"colour = {colour!r}: allowed {', '.join(COLOURINGS)}", key="colour", value=colour,
                         allowed=", ".join(COLOURINGS))
    if ax is None:
        ax = new_axes()
    L, tilt = float(frame.box), float(frame.tilt)
    pos = np.asarray(frame.pos, dtype=float)
    n = len(pos)
    m = (max(0.2 * L, 3.0 * RADIUS) if margin is None else float(margin)) if images else 1.05 * RADIUS
    lo, hi = -m, L + m
    labels = cluster_labels(pos, L, tilt, 0.1) if n else np.zeros(0, dtype=np.int64)
    pi, pj, pd = pair_displacements(pos, L, tilt)
    close = np.hypot(pd[:, 0], pd[:, 1]) < 2.0 * RADIUS + NEIGHBOUR_GAP
    nclusters = int(labels.max()) + 1 if n else 0
    order = None
    if colour == "cluster":
        colours = np.array(cluster_colours(labels, np.stack([pi[close], pj[close]], axis=1)), dtype=object)
    else:
        from .sd.structure import local_bond_order

        p_fold = int(colour[3:])
        psi = local_bond_order(pos, L, tilt, p_fold)[0] if n else np.zeros(0, complex)
        order = (p_fold, float(abs(psi.mean())) if n else 0.0, float(np.abs(psi).mean()) if n else 0.0)
        colours = np.empty(n, dtype=object)
        colours[:] = [tuple(c) for c in order_colours(psi)]

    def discs(centres, cols, gid, alpha, z):
        coll = EllipseCollection(np.full(len(centres), 2 * RADIUS), np.full(len(centres), 2 * RADIUS),
                                 np.zeros(len(centres)), units="xy", offsets=centres, offset_transform=ax.transData,
                                 facecolors=list(cols), edgecolors="0.25", linewidths=0.4, alpha=alpha, zorder=z)
        coll.set_gid(gid)
        ax.add_collection(coll)
        return coll

    # faint images first, then the cell's own spheres over them
    shifts = [s for s in _image_shifts(L, tilt) if (s[0], s[1]) != (0, 0)] if images else []
    img_c, img_col = [], []
    for _, _, sh in shifts:
        c = pos + sh
        keep = np.all((c > lo - RADIUS) & (c < hi + RADIUS), axis=1)
        img_c.append(c[keep])
        img_col.append(colours[keep])
    if images:
        discs(np.concatenate(img_c) if img_c else np.zeros((0, 2)),
              np.concatenate(img_col) if img_col else [], "image-spheres", 0.3, 1)
    discs(pos, colours, "spheres", 0.9, 2)

    # orientation ticks: centre to 0.8 of the radius along the angle
    ang = np.asarray(frame.angle, dtype=float)
    tip = pos + 0.8 * RADIUS * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    ticks = LineCollection(np.stack([pos, tip], axis=1), colors="0.2", linewidths=0.6, zorder=3)
    ticks.set_gid("orientation")
    ax.add_collection(ticks)

    # contact network: centre i to the nearest image of centre j, and for a contact through the
    # boundary its other end, from the image of centre i to centre j; both clipped to the cell
    from matplotlib.patches import Rectangle

    keep = slice(None) if contacts else slice(0)
    ci = np.asarray(frame.contact_i, dtype=np.int64)[keep]
    cj = np.asarray(frame.contact_j, dtype=np.int64)[keep]
    lam = np.asarray(frame.lam, dtype=float)[keep]
    stick = np.asarray(frame.sticking, dtype=bool)[keep]
    scale = scale if scale is not None else force_scale([frame])
    d = minimum_image(pos[cj] - pos[ci], L, tilt) if len(ci) else np.zeros((0, 2))
    seg = np.stack([pos[ci], pos[ci] + d], axis=1) if len(ci) else np.zeros((0, 2, 2))
    crossing = ~np.all(np.isclose(seg[:, 1], pos[cj], rtol=0.0, atol=1e-9 * L), axis=1)
    back = np.stack([pos[cj] - d, pos[cj]], axis=1)[crossing]
    width = _widths(lam, scale)
    clip = Rectangle((0.0, 0.0), L, L, transform=ax.transData, facecolor="none", edgecolor="none")

    def network(segs, sel, gid, style, alpha=1.0, z=5, clipped=True):
        lc = LineCollection(segs, linewidths=width[sel], colors=style["color"], linestyles=style["linestyle"],
                            capstyle="round", alpha=alpha, zorder=z)
        lc.set_gid(gid)
        ax.add_collection(lc)
        if clipped:
            lc.set_clip_path(clip)
        return lc

    for kind, on, style in (("sticking", stick, STICKING_STYLE), ("sliding", ~stick, SLIDING_STYLE)):
        network(seg[on], on, f"contacts-{kind}", style)
        network(back[on[crossing]], np.flatnonzero(crossing)[on[crossing]], f"contacts-{kind}-wrapped", style)
    if images:
        # every contact piece again, faintly, in the images around the cell
        others = [sh for m1, m2, sh in _image_shifts(L, tilt) if (m1, m2) != (0, 0)]
        k_all = np.concatenate([np.arange(len(seg)), np.flatnonzero(crossing)])
        pieces = np.concatenate([seg, back])
        segs = np.concatenate([pieces + sh for sh in others]) if others else np.zeros((0, 2, 2))
        which = np.tile(k_all, len(others))
        inside = np.all((segs.min(axis=1) < hi) & (segs.max(axis=1) > lo), axis=1)
        segs, which = segs[inside], which[inside]
        lc = LineCollection(segs, linewidths=width[which],
                            colors=[STICKING_STYLE["color"] if stick[k] else SLIDING_STYLE["color"] for k in which],
                            linestyles=[STICKING_STYLE["linestyle"] if stick[k] else SLIDING_STYLE["linestyle"]
                                        for k in which] or "solid",
                            alpha=0.3, capstyle="round", zorder=4)
        lc.set_gid("image-contacts")
        ax.add_collection(lc)

    # the cell and, faintly, the outlines of its images (rows shifted by tilt L)
    square = np.array([[0, 0], [L, 0], [L, L], [0, L], [0, 0]], dtype=float)
    cell = ax.plot(square[:, 0], square[:, 1], color="black", lw=1.4, zorder=6)[0]
    cell.set_gid("cell")
    if images:
        outl = [square + sh for m1, m2, sh in _image_shifts(L, tilt) if (m1, m2) != (0, 0)]
        oc = LineCollection(outl, colors="0.45", linewidths=0.7, linestyles=(0, (4, 3)), zorder=5.5)
        oc.set_gid("image-cells")
        ax.add_collection(oc)
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_aspect("equal")
    ax.set_xlabel("$x/a$")
    ax.set_ylabel("$y/a$")
    ax.tick_params(labelsize="small")
    if title:   # plain text (mathtext would be parsed again for every frame of a movie)
        c = n * math.pi / L ** 2
        tail = (f"{nclusters} clusters (⟨m⟩ = {n / max(nclusters, 1):.3g})" if order is None else
                f"ψ{order[0]}: global {order[1]:.2f}, local {order[2]:.2f}")
        ax.set_title((f"N = {n}, c = {c:.3g}, strain γ = {frame.strain:.3f} (tilt {tilt:+.3f}), step {frame.step}\n"
                      f"η/μ = {frame.eta:.4g},  N₁/(μ γ̇) = {frame.n1:+.4g},  {len(frame.contact_i)} contacts,  {tail}"
                      ).replace("-", "−"), fontsize="medium")
    if legend:
        handles = [Line2D([], [], lw=2.2, **STICKING_STYLE, label=f"sticking contact ({int(stick.sum())})"),
                   Line2D([], [], lw=2.2, **SLIDING_STYLE, label=f"sliding contact ({int((~stick).sum())})"),
                   Line2D([], [], lw=MAX_WIDTH, color="0.35", label=f"width ∝ normal force λ; widest: λ ≥ {scale:.3g}"),
                   *([Patch(facecolor=CLUSTER_COLOURS[0], edgecolor="0.25", label="a cluster (gap < 0.1 a)"),
                      Patch(facecolor=SINGLE_COLOUR, edgecolor="0.25", label="a sphere alone")] if order is None else
                     [Patch(facecolor=tuple(order_colours(np.array([1.0]))[0]), edgecolor="0.25",
                            label=f"hue: orientation of local {order[0]}-fold order"),
                      Patch(facecolor=(ORDER_PALE,) * 3, edgecolor="0.25", label=f"pale: |ψ{order[0]}| → 0")]),
                   Patch(facecolor=SINGLE_COLOUR, edgecolor="0.25", alpha=0.3, label="periodic images")]
        if not contacts:
            handles = handles[3:]
        if not images:
            handles = handles[:-1]
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.07), ncol=3, fontsize="small",
                  frameon=False, handlelength=2.4, columnspacing=1.5)
    return ax


def save(frame: Frame, path: str | Path, *, images: bool = True, dpi: float = 150.0,
         scale: float | None = None, colour: str = "cluster") -> Path:
    """Draw one frame into ``path`` (PNG, PDF or SVG by its suffix), written to a temporary name
    and renamed."""
    path = Path(path)
    if path.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise InputError(f"picture {path}: the suffix must be .png, .pdf or .svg", key="out", value=str(path),
                         allowed=".png, .pdf, .svg")
    ax = draw(frame, images=images, scale=scale, colour=colour)
    with _temporary(path) as tmp:
        ax.figure.savefig(tmp, dpi=dpi)
    return path


class _temporary:
    """A temporary file beside ``path`` with the same suffix (writers infer the format from it),
    renamed onto ``path`` on success and removed on failure."""

    def __init__(self, path: Path):
        self.path = path

    def __enter__(self) -> Path:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=self.path.parent, prefix=f".{self.path.stem}.", suffix=self.path.suffix)
        os.close(fd)
        self.tmp = Path(tmp)
        return self.tmp

    def __exit__(self, exc_type, *_):
        try:
            if exc_type is None:
                mask = os.umask(0)
                os.umask(mask)
                os.chmod(self.tmp, 0o666 & ~mask)
                os.replace(self.tmp, self.path)
        finally:
            if self.tmp.exists():
                self.tmp.unlink()


def movie(frames: Iterable[Frame], path: str | Path, fps: float = 10.0, progress: bool = True, *,
          images: bool = True, dpi: float = 100.0, size: float = 7.0, scale: float | None = None,
          colour: str = "cluster") -> Path:
    """Write the frames as a movie: ``.mp4`` (H.264 through the ffmpeg binary of imageio-ffmpeg)
    or ``.gif`` (pillow), one line-width scale for every frame (:func:`force_scale` of all of
    them unless ``scale`` is given), with a tqdm progress bar on stderr if ``progress``. The
    file is written to a temporary name and renamed when complete."""
    from matplotlib import rc_context
    from matplotlib.animation import FFMpegWriter, PillowWriter
    from tqdm import tqdm

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in MOVIE_SUFFIXES:
        raise InputError(f"movie {path}: the suffix must be .mp4 or .gif", key="movie", value=str(path),
                         allowed=", ".join(MOVIE_SUFFIXES))
    if not (fps > 0 and math.isfinite(fps)):
        raise InputError(f"fps = {fps}: must be a positive number", key="fps", value=fps, allowed="> 0")
    frames = frames if isinstance(frames, Sequence) else list(frames)
    if not len(frames):
        raise InputError(f"movie {path}: no frames to draw")
    scale = force_scale(frames) if scale is None else scale
    ax = new_axes(size, dpi)
    fig = ax.figure
    rc = {}
    if suffix == ".mp4":
        import imageio_ffmpeg
        rc["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
        writer = FFMpegWriter(fps=fps, codec="h264", bitrate=-1,
                              extra_args=["-pix_fmt", "yuv420p", "-crf", "20", "-f", "mp4"])
    else:
        writer = PillowWriter(fps=fps)
    with rc_context(rc), _temporary(path) as tmp:
        with writer.saving(fig, str(tmp), dpi):
            for f in tqdm(frames, desc=f"movie {path.name}", unit="frame", disable=not progress, leave=False):
                ax.clear()
                draw(f, ax, images=images, scale=scale, colour=colour)
                writer.grab_frame()
    return path
