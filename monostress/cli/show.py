"""``monostress show``: a picture or a movie of an SD trajectory (a GSD file of
:mod:`monostress.trajectory`, or the trajectory a sweep kept for a run in the store)."""

from __future__ import annotations

from pathlib import Path

import click

from ..errors import InputError

DEFAULT_STORE = "results/store"


class ShowInputError(click.ClickException):
    """Bad input: ``Error: ...`` on one line, exit status 2 (also under a CliRunner)."""

    exit_code = 2


def resolve(target: str, store: str | None) -> Path:
    """The GSD file of ``target``: a path to a .gsd file, or a run id (or a unique prefix of one)
    whose trajectory is ``<store>/trajectories/<kind>/<run_id>.gsd``."""
    path = Path(target)
    if path.suffix == ".gsd" or path.is_file():
        if not path.is_file():
            raise InputError(f"{target}: no such trajectory file")
        return path
    root = Path(store or DEFAULT_STORE)
    if not root.is_dir():
        raise InputError(f"{target} is not a .gsd file and the store {root} does not exist (give FILE.gsd, or "
                         f"RUN_ID with --store DIR)")
    base = root / "trajectories"
    exact = sorted(base.glob(f"*/{target}.gsd")) if base.is_dir() else []
    found = exact or (sorted(base.glob(f"*/{target}*.gsd")) if base.is_dir() and target else [])
    if len(found) == 1:
        return found[0]
    if len(found) > 1:
        names = ", ".join(p.stem for p in found[:4]) + (", ..." if len(found) > 4 else "")
        raise InputError(f"run id prefix {target} matches {len(found)} trajectories in {root} ({names}): give more "
                         f"of the run id")
    raise InputError(f"run {target} has no trajectory in the store {root} (looked for "
                     f"{base}/<kind>/{target}.gsd; a sweep keeps one only for runs made with trajectories on)")


@click.command("show")
@click.argument("target", metavar="FILE.gsd|RUN_ID")
@click.option("--store", "store", type=click.Path(file_okay=False), default=None,
              help=f"Run store holding trajectories/<kind>/<run_id>.gsd, for a RUN_ID [default: {DEFAULT_STORE}].")
@click.option("--frame", "frame", type=int, default=None, metavar="K",
              help="Frame to draw, 0-based, negative from the end [default: the last].")
@click.option("--out", "out", type=click.Path(dir_okay=False), default=None, metavar="PATH",
              help="Picture of the frame, .png, .pdf or .svg [default: <name>_frame<K>.png here].")
@click.option("--movie", "movie", type=click.Path(dir_okay=False), default=None, metavar="PATH",
              help="Write a movie of the trajectory instead, .mp4 (ffmpeg) or .gif.")
@click.option("--every", "every", type=click.IntRange(min=1), default=1, show_default=True, metavar="K",
              help="Movie: draw every K-th frame.")
@click.option("--fps", "fps", type=click.FloatRange(min=0.1, max=120.0), default=10.0, show_default=True,
              help="Movie: frames per second.")
@click.option("--dpi", "dpi", type=click.FloatRange(min=20.0, max=600.0), default=None,
              help="Resolution [default: 150 for a picture, 100 for a movie].")
@click.option("--no-images", "no_images", is_flag=True, help="Draw the cell only, without its periodic images.")
@click.option("--colour", "colour", type=click.Choice(["cluster", "psi4", "psi6"]), default="cluster",
              show_default=True,
              help="Colour the spheres by cluster, or by the orientation (hue) and strength (fading to pale) of "
                   "their local four- or six-fold bond order.")
@click.option("--progress/--no-progress", default=True, show_default=True, help="Movie: a progress bar on stderr.")
def show(target, store, frame, out, movie, every, fps, dpi, no_images, colour, progress) -> None:
    """Draw a frame of a trajectory (spheres coloured by cluster, contact network with widths
    proportional to the normal force, sticking and sliding contacts, the periodic images), or
    write a movie of it.

    \b
    monostress show run.gsd --frame 10 --out snap.png
    monostress show run.gsd --movie run.mp4 --every 5
    monostress show 3fa2c1 --store results/store --movie run.gif
    monostress show run.gsd --colour psi6          # ordered domains (hexatic order)
    """
    from .. import show as drawing
    from ..trajectory import frame_count, read_frame, read_trajectory

    try:
        if movie is not None and (frame is not None or out is not None):
            raise InputError("--movie writes every frame (see --every): it does not take --frame or --out")
        if movie is None and every != 1:
            raise InputError("--every is for --movie")
        path = resolve(target, store)
        if movie is not None:
            if Path(movie).suffix.lower() not in drawing.MOVIE_SUFFIXES:
                raise InputError(f"--movie {movie}: the suffix must be .mp4 or .gif")
            n = frame_count(path)
            if n == 0:
                raise InputError(f"{path}: the trajectory has no frames")
            frames = list(read_trajectory(path, 0, None, every))
            drawing.movie(frames, movie, fps=fps, progress=progress, images=not no_images, dpi=dpi or 100.0,
                          colour=colour)
            click.echo(f"wrote {movie} ({len(frames)} frames of {n})")
            return
        k = -1 if frame is None else frame
        if out is not None and Path(out).suffix.lower() not in (".png", ".pdf", ".svg"):
            raise InputError(f"--out {out}: the suffix must be .png, .pdf or .svg")
        f = read_frame(path, k)
        if out is None:
            out = f"{path.stem}_frame{k % frame_count(path)}.png"
        drawing.save(f, out, images=not no_images, dpi=dpi or 150.0, colour=colour)
        click.echo(f"wrote {out}")
    except InputError as exc:
        raise ShowInputError(" ".join(str(exc).split())) from None
    except OSError as exc:
        raise click.ClickException(f"cannot write {exc.filename or movie or out}: {exc.strerror or exc}") from None
