"""`gem3d capture`: simulate the structured-light scanner, decode raw fields, import a rig."""

from __future__ import annotations

from collections import Counter
from dataclasses import replace
from pathlib import Path

import click
import numpy as np

from gem3d.dataset.curate import copy_tree
from gem3d.dataset.errors import GemFileError
from gem3d.dataset.export import write_png, write_points
from gem3d.dataset.reader import GemFile
from gem3d.dataset.writer import create
from gem3d.tools.capture.calibration_import import load_calibration
from gem3d.tools.capture.captures_file import SimulationOptions, decode_video, simulate_captures
from gem3d.tools.capture.field_sim import CaptureParams
from gem3d.tools.capture.rig_file import calibration_tree
from gem3d.tools.face.overlay import depth_overlay

from .options import message, output_option, progress, seed_option


@click.group()
def capture() -> None:
    """The camera/projector scanner: (6,2)-BCSL capture, decoding, calibration."""


@capture.command()
@click.argument("subjects", type=click.Path(dir_okay=False))
@output_option
@seed_option
@click.option(
    "--noise-scale", type=float, default=1.0, show_default=True, help="Camera noise x this."
)
@click.option("--video", "videos", multiple=True, help="Only these videos (repeatable).")
@click.option("--no-ground-truth", is_flag=True, help="Leave out the evaluation copy of the truth.")
def simulate(
    subjects: str,
    output: str,
    seed: int,
    noise_scale: float,
    videos: tuple[str, ...],
    no_ground_truth: bool,
) -> None:
    """Film the videos of a SUBJECTS file with the simulated scanner into a captures file."""
    params = CaptureParams().with_noise_scale(noise_scale)
    options = SimulationOptions(params=params, ground_truth=not no_ground_truth, seed=seed)
    with GemFile(subjects, ("subjects",)) as f:
        chosen = list(videos) or list(f.videos)
        frames = sum(f.video(v).n_frames for v in chosen if v in f.videos)
    with progress(total=len(chosen), desc="filming", unit="video") as bar:
        content_id = simulate_captures(
            subjects, output, options=options, videos=chosen, progress=bar.update
        )
    message(f"wrote {output} ({len(chosen)} videos, {frames} frames, {content_id[:19]})")


@capture.command()
@click.argument("captures", type=click.Path(dir_okay=False))
@click.option("--video", "videos", multiple=True, help="Only these videos (repeatable).")
@click.option("--frame", type=int, default=None, help="Frame to export (default: the middle one).")
@click.option(
    "--png", type=click.Path(dir_okay=False), help="Texture of that frame with its points by depth."
)
@click.option("--ply", type=click.Path(dir_okay=False), help="That frame's range points as PLY.")
def decode(
    captures: str, videos: tuple[str, ...], frame: int | None, png: str | None, ply: str | None
) -> None:
    """Decode raw fields into texture and range points; print per-video statistics."""
    with GemFile(captures, ("captures",)) as f:
        chosen = list(videos) or list(f.videos)
        click.echo(f"{'video':32s} {'frames':>6s} {'ok':>5s} {'points/frame':>12s}  flagged")
        for vid in chosen:
            n = f.video(vid).n_frames
            pick = n // 2 if frame is None else frame
            if not 0 <= pick < n:
                raise GemFileError(
                    captures, f"no frame {pick} (video {vid} has {n})", f"/videos/{vid}"
                )
            statuses: Counter = Counter()
            points = []
            for out in progress(decode_video(f, vid), total=n, desc=vid, unit="frame", leave=False):
                statuses[out.status] += 1
                points.append(len(out.points))
                if out.frame_index == pick and vid == chosen[0]:
                    _export(out, png, ply)
            flagged = ", ".join(f"{k} {v}" for k, v in sorted(statuses.items()) if k != "ok") or "-"
            click.echo(f"{vid:32s} {n:6d} {statuses['ok']:5d} {np.mean(points):12.0f}  {flagged}")


def _export(out, png: str | None, ply: str | None) -> None:
    if png:
        write_png(png, depth_overlay(out.texture, out.pixels, out.points[:, 2]))
        message(
            f"wrote {png} (frame {out.frame_index}, {len(out.points)} points, status {out.status})"
        )
    if ply:
        if not len(out.points):
            raise click.ClickException(
                f"frame {out.frame_index} has no range points ({out.status})"
            )
        write_points(ply, out.points)
        message(f"wrote {ply}")


@capture.group()
def calibration() -> None:
    """Rig calibrations of capture sessions."""


@calibration.command("import")
@click.argument("file", type=click.Path(exists=True, dir_okay=False))
@output_option
@click.option("--session", required=True, help="Session name.")
@click.option("--date", default="unknown", show_default=True, help="Session date, ISO 8601.")
@click.option("--rig-name", default="lab scanner", show_default=True)
@click.option(
    "--window-start", type=int, help="First stripe the projector shows (default: the rig's)."
)
def import_calibration(
    file: str, output: str, session: str, date: str, rig_name: str, window_start: int | None
) -> None:
    """Read an OpenCV-style YAML/JSON calibration into a session of a captures file.

    Creates OUTPUT, or adds the session to an existing captures file (atomically).
    """
    try:
        rig = load_calibration(file)
    except (ValueError, OSError) as exc:
        raise click.ClickException(str(exc)) from None
    if window_start is not None:
        rig = replace(rig, window_start=window_start)
    tree, code = calibration_tree(rig)
    if Path(output).exists():
        with GemFile(output, ("captures",)) as src:
            if session in src.sessions:
                raise GemFileError(
                    output, f"duplicate session id {session!r}", f"/sessions/{session}"
                )
            with create(output, "captures", overwrite=True) as out:
                copy_tree(src.h5, out.h5)
                out.add_session(session, tree, date=date, rig=rig_name, simulated=False, code=code)
    else:
        with create(output, "captures") as out:
            out.add_session(session, tree, date=date, rig=rig_name, simulated=False, code=code)
            out.h5.require_group("subjects")
            out.h5.require_group("videos")
    message(f"session {session} written to {output}")
