"""`gem3d eval report`: one self-contained HTML page (its pictures beside it) of a set of
rescored submissions: the leaderboard, confusion matrices, accuracy per subject, the
posterior of chosen videos over time, transition examples, the manifold, and editing
examples as GIFs and as interactive 3D (plotly, its JavaScript inlined: works offline)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from gem3d.dataset.atomic import atomic_dir
from gem3d.dataset.export import write_png
from gem3d.dataset.reader import GemFile
from gem3d.dataset.schema import EXPRESSIONS
from gem3d.tools.capture.video_camera import video_view
from gem3d.tools.edit.animation import write_gif
from gem3d.tools.edit.render import edited_images, strip
from gem3d.tools.face.topology import generic_model
from gem3d.tools.manifold.figure import manifold_image
from gem3d.tools.manifold.training import TrainedManifold

from . import targets
from .check import pairs_of
from .editing import TARGET, TRIGGER, edits_folder
from .html_page import escape, page
from .leaderboard import Entry, html_table, method_details, paired_html, paired_rows, table
from .recognition_metrics import Pair, confusion, frame_accuracy
from .report_figures import (
    chosen_examples,
    confusion_image,
    per_subject_image,
    posterior_truth_image,
)

PAPER_METHOD = "gem3d"
MAX_3D_FRAMES = 12  # frames of an edit in its interactive view
GIF_MARGIN = 3  # frames shown before and after an edit in its GIF


def _figure(folder: Path, name: str, image: np.ndarray, caption: str) -> str:
    write_png(folder / name, image)
    return f"<figure><img src='{escape(name)}' alt='{escape(caption)}'><figcaption>" \
        f"{escape(caption)}</figcaption></figure>"  # fmt: skip


def _weights(truth) -> np.ndarray:
    if truth.weights is not None:
        return truth.weights
    w = np.zeros((len(truth.intensity), len(EXPRESSIONS)))
    w[:, EXPRESSIONS.index(truth.expression)] = truth.intensity
    return w


def _featured(entries: Sequence[Entry]) -> list[Entry]:
    """The best-ranked submission and the paper's method's, once each."""
    featured = [entries[0]]
    featured += [e for e in entries if e.results.name == PAPER_METHOD and e is not entries[0]][:1]
    return featured


def _posterior_sections(folder: Path, featured: list[Entry], pairs: dict[str, list[Pair]],
                        examples: int) -> str:  # fmt: skip
    parts = ["<h2>Posterior over time</h2>"]
    transitions = ["<h2>Transitions</h2>"]
    for e in featured:
        name = e.results.name
        by_id = {t.video_id: (t, p) for t, p in pairs[e.path]}
        basic = {v: t.expression for v, (t, _) in by_id.items() if t.kind == "basic"}
        for vid in chosen_examples(list(basic), basic, examples):
            t, p = by_id[vid]
            image = posterior_truth_image(p, _weights(t), f"{name}: {vid}")
            caption = f"{name}, {vid}: p(S_t | I_0:t) against the truth"
            parts.append(_figure(folder, f"posterior-{name}-{vid}.png", image, caption))
        for vid in sorted(v for v, (t, _) in by_id.items() if t.kind == "transition")[:2]:
            t, p = by_id[vid]
            image = posterior_truth_image(p, _weights(t), f"{name}: {vid}")
            caption = f"{name}, {vid}: the posterior follows A to B"
            transitions.append(_figure(folder, f"transition-{name}-{vid}.png", image, caption))
    if len(transitions) == 1:
        transitions.append("<p class='note'>This database has no transition videos.</p>")
    return "\n".join(parts + transitions)


def interactive_edit(dense: np.ndarray, changed: np.ndarray, title: str, first: bool) -> str:
    """The edited dense meshes (T, Vd, 3) of the changed frames as a rotatable 3D view that
    plays the frames (plotly; its JavaScript inlined with the first view)."""
    import plotly.graph_objects as go
    import plotly.io as pio

    quads = generic_model().dense_faces
    tri = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    frames = np.flatnonzero(changed)
    frames = frames[np.linspace(0, len(frames) - 1, min(MAX_3D_FRAMES, len(frames))).astype(int)]

    def mesh(t: int) -> go.Mesh3d:
        x, y, z = np.round(dense[t].T * [[1], [-1], [-1]], 1)  # camera frame, y and z flipped
        i, j, k = tri.T
        return go.Mesh3d(x=x, y=y, z=z, i=i, j=j, k=k, color="#d9b8a0", flatshading=False)

    def moved(t: int) -> go.Mesh3d:  # a frame changes the vertices only
        x, y, z = np.round(dense[t].T * [[1], [-1], [-1]], 1)
        return go.Mesh3d(x=x, y=y, z=z)

    fig = go.Figure(data=[mesh(frames[0])],
                    frames=[go.Frame(data=[moved(t)], name=str(t)) for t in frames])  # fmt: skip
    fig.update_layout(
        title=title, height=520, margin={"l": 0, "r": 0, "t": 40, "b": 0},
        scene={"aspectmode": "data", "xaxis": {"visible": False}, "yaxis": {"visible": False},
               "zaxis": {"visible": False}, "camera": {"eye": {"x": 0, "y": 0, "z": 1.8},
                                                       "up": {"x": 0, "y": 1, "z": 0}}},
        updatemenus=[{"type": "buttons", "buttons": [
            {"label": "play", "method": "animate",
             "args": [None, {"frame": {"duration": 120}, "fromcurrent": True}]}]}],
        sliders=[{"steps": [{"label": str(t), "method": "animate",
                             "args": [[str(t)], {"mode": "immediate"}]} for t in frames]}],
    )  # fmt: skip
    return pio.to_html(fig, include_plotlyjs=bool(first), full_html=False)


def _editing_section(folder: Path, entries: Sequence[Entry], f: GemFile, examples: int) -> str:
    parts = ["<h2>Editing</h2>",
             f"<p class='note'>Eq. 7 with gamma 0.5: {TRIGGER} to {TARGET}, applied to every "
             "held-out video; errors are mean per-vertex distances (mm) to the simulator's mesh "
             "of the same subject performing the target at the input's intensity and pose, in "
             "its closest style, over the fired frames.</p>"]  # fmt: skip
    first = True
    for e in entries:
        if e.results.edits is None:
            continue
        if e.editing:
            rows = "".join(f"<tr><td class='text'>{escape(k)}</td><td>{v:.3f}</td></tr>"
                           if isinstance(v, float) else
                           f"<tr><td class='text'>{escape(k)}</td><td>{escape(v)}</td></tr>"
                           for k, v in e.editing.items())  # fmt: skip
            parts.append(f"<h3>{escape(e.results.name)}</h3><table>{rows}</table>")
        fired = e.results.edits["fired"]
        candidates = [v for v, n in sorted(fired.items(), key=lambda kv: -kv[1]) if n]
        trigger = [v for v in candidates if f.video(v).expression == TRIGGER] or candidates
        for vid in trigger[:examples]:
            with GemFile(edits_folder(e.path) / f"{vid}.h5", ("edit",)) as edit:
                dense = edit["edit/dense"].read()
                changed = edit["edit/changed"].read()
            moved = np.flatnonzero(changed)
            shown = slice(max(moved[0] - GIF_MARGIN, 0), moved[-1] + GIF_MARGIN + 1)
            inputs, images = edited_images(f, vid, dense[shown], changed[shown], shown.start)
            strips = strip(inputs, dense[shown], images, video_view(f, vid))
            name = f"edit-{e.results.name}-{vid}.gif"
            write_gif(folder / name, [s[::2, ::2] for s in strips])  # half size
            parts.append(f"<figure><img src='{escape(name)}' alt='edit of {escape(vid)}'>"
                         f"<figcaption>{escape(vid)} edited by {escape(e.results.name)}: input | "
                         "edited dense mesh | edited image</figcaption></figure>")  # fmt: skip
            parts.append(interactive_edit(dense, changed, f"{vid}: the edited dense mesh "
                                          "(drag to rotate, play the frames)", first))  # fmt: skip
            first = False
    return "\n".join(parts) if len(parts) > 2 else ""


def write_report(
    folder: str | os.PathLike,
    entries: Sequence[Entry],
    f: GemFile,
    *,
    model: TrainedManifold | None = None,
    examples: int = 3,
) -> Path:
    """Write the report into the new `folder` (index.html and its pictures); its path."""
    df = table(entries)
    ranked = [next(e for e in entries if e.path == p) for p in df["file"]]
    pairs = {e.path: e.pairs or pairs_of(e.results, f) for e in ranked}
    for e in ranked:
        e.pairs = pairs[e.path]
    paired = paired_rows(ranked) if len(ranked) > 1 else []
    protocol = ranked[0].results.protocol.name
    with atomic_dir(folder) as tmp:
        body = [f"<p class='note'>Database {escape(f.path.name)} ({escape(f.content_id)}), "
                f"protocol {escape(protocol)}.</p>",
                "<h2>Leaderboard</h2>", html_table(df), paired_html(paired),
                targets.html(targets.targets(ranked, paired), protocol),
                method_details(ranked)]  # fmt: skip
        body.append("<h2>Confusion matrices (frames)</h2>")
        matrices = {e.results.name: confusion(pairs[e.path]) for e in ranked}
        body.append(_figure(tmp, "confusion.png", confusion_image(matrices),
                            "frames with intensity >= 0.3, rows normalised"))  # fmt: skip
        body.append("<h2>Accuracy per subject</h2>")
        per_subject = {}
        for e in ranked:
            subjects = sorted({t.subject for t, _ in pairs[e.path]})
            per_subject[e.results.name] = {
                s: frame_accuracy([(t, p) for t, p in pairs[e.path] if t.subject == s])
                for s in subjects
            }
        body.append(_figure(tmp, "per-subject.png", per_subject_image(per_subject),
                            "frame accuracy of each held-out subject"))  # fmt: skip
        body.append(_posterior_sections(tmp, _featured(ranked), pairs, examples))
        if model is not None:
            body.append("<h2>The generalized manifold</h2>")
            body.append(_figure(tmp, "manifold.png", manifold_image(model),
                                "training frames embedded, three of the six axes"))  # fmt: skip
        body.append(_editing_section(tmp, ranked, f, max(1, examples - 1)))
        (tmp / "index.html").write_text(page("gem3d evaluation report", "\n".join(body)), "utf-8")
    return Path(folder) / "index.html"
