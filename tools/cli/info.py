"""`gem3d info`: what a file holds, once it passes a quick check."""

from __future__ import annotations

import json

import click

from gem3d.dataset.errors import GemFileError, Severity
from gem3d.dataset.reader import GemFile
from gem3d.dataset.summary import frames_table, human_bytes, summary
from gem3d.dataset.validate import validate


def quick_check(file: str) -> None:
    """Refuse a file failing the structure check (no data read): a summary of an invalid
    file, its stored content id above all, would pass for a good one."""
    errors = [i for i in validate(file, check_data=False) if i.severity is Severity.ERROR]
    if errors:
        more = f"; {len(errors) - 1} more errors" if len(errors) > 1 else ""
        raise GemFileError(
            file,
            f"fails a quick check: {errors[0].reason}{more} (gem3d validate {file} lists all)",
            errors[0].path,
        )


@click.command()
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="The summary as JSON.")
def info(file: str, as_json: bool) -> None:
    """Kind, content id, schema version, subjects x expressions x frames, sizes.

    FILE is first checked for structure (no data read; exit 1 and the first error if it
    fails); the content id shown is the stored one, which `gem3d validate` recomputes."""
    quick_check(file)
    with GemFile(file) as f:
        s = summary(f)
        s.update(trained_or_edited(f))
        table = frames_table(f)
    if as_json:
        s["frames_table"] = json.loads(table.to_json()) if not table.empty else {}
        click.echo(json.dumps(s, indent=2))
        return
    click.echo(render_summary(s, table))


def trained_or_edited(f: GemFile) -> dict:
    """What a model file was trained on, or what an edit file changed."""
    if f.kind == "model":
        t = f["training"]
        return {
            "trained_on": sorted(t["subjects"][()]),
            "held_out": sorted(t["held_out"][()]),
            "training_videos": len(t["videos"]),
            "embedded_points": len(f["manifold/embedding"]),
            "clusters": len(f["clusters/centres"]),
            "database_content_id": t.attrs["database_content_id"],
        }
    if f.kind == "edit":
        e = f["edit"]
        return {
            "edited_video": e.attrs["video"],
            "fired_frames": int(e["fired"][()].sum()),
            "changed_frames": int(e["changed"][()].sum()),
            "frames": len(e["fired"]),
            "database_content_id": e.attrs["database_content_id"],
        }
    return {}


def render_summary(s: dict, table) -> str:
    lines = [
        f"file            {s['file']}",
        f"kind            {s['kind']}",
        f"schema          {s['schema_version']}",
        f"content id      {s['content_id']} (as stored; gem3d validate recomputes it)",
        f"created         {s['created']} (gem3d {s['gem3d_version']})",
    ]
    if "trained_on" in s:
        lines += [
            f"trained on      {', '.join(s['trained_on'])} (held out: "
            f"{', '.join(s['held_out']) or 'none'})",
            f"manifold        {s['training_videos']} videos, {s['embedded_points']} embedded"
            f" points, {s['clusters']} clusters",
            f"database        {s['database_content_id']}",
        ]
    elif "edited_video" in s:
        lines += [
            f"edited video    {s['edited_video']}: F fired on {s['fired_frames']} of"
            f" {s['frames']} frames, {s['changed_frames']} changed",
            f"database        {s['database_content_id']}",
        ]
    else:
        lines += [
            f"subjects        {s['subjects']}",
            f"videos          {s['videos']}",
            f"frames          {s['frames']}",
            f"sessions        {s['sessions']}",
            f"splits          {', '.join(s['splits']) or '-'}",
        ]
    lines += [
        f"size            {human_bytes(s['file_bytes'])}"
        + "".join(
            f", {k} {human_bytes(v)}" for k, v in s["group_bytes"].items() if k != "specifications"
        )
    ]
    if s.get("neutrals"):
        lines.append("neutrals        " + ", ".join(f"{k} {n}" for k, n in s["neutrals"].items()))
    if s.get("raw_companion"):
        lines.append(f"raw companion   {s['raw_companion']}")
    if not table.empty:
        lines += ["", "frames per subject and expression:", table.to_string()]
    return "\n".join(lines)
