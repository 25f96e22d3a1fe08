"""Synthetic subjects performing expressions, with exact ground truth: the embedded default data.

A subject is an identity (neutral face), a texture and a way of performing; a video is that
subject's action-unit activations over time, plus blinks, involuntary motion and head motion.
Everything random is drawn from generators spawned off one seed, per subject and per video.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field

import numpy as np

from gem3d.dataset.schema import EXPRESSIONS
from gem3d.tools.face.topology import FaceModel, generic_model

from . import timeline
from .action_units import AU_CODES, AU_INDEX, SubjectActionUnits, subject_action_units
from .anatomy import measure_anatomy
from .expressions import STYLES
from .identity import neutral_face, sample_identity
from .performance import Performance, sample_performance
from .skin_colour import SkinTraits, sample_traits
from .texture import albedo_texture

FPS = 30.0
QUICK = timeline.Durations(lead=(2, 3), onset=(4, 6), apex=(3, 5), offset=(4, 6), tail=(2, 3))
PAPER = timeline.Durations(
    lead=(4, 12), onset=(10, 24), apex=(12, 26), offset=(10, 24), tail=(4, 12)
)


@dataclass(frozen=True)
class Preset:
    """How many subjects, which sexes, how long the videos, how many probe videos."""

    name: str
    n_subjects: int
    durations: timeline.Durations
    probes_per_subject: int = 2  # one transition and one blend
    texture_size: int = 512
    head_motion: timeline.HeadMotion = field(default_factory=timeline.HeadMotion)

    def sex(self, index: int) -> str:
        return "female" if index % 2 == 0 else "male"


PRESETS = {
    "quick": Preset("quick", 4, QUICK, texture_size=256),
    "paper": Preset("paper", 6, PAPER, probes_per_subject=0),  # the paper's 36 videos only
    "large": Preset("large", 100, PAPER),
}


@dataclass(frozen=True)
class Subject:
    """One synthetic subject."""

    id: str
    sex: str
    identity: np.ndarray  # (P,)
    neutral: np.ndarray  # (Vd, 3) head frame
    performance: Performance
    skin: SkinTraits
    texture: np.ndarray  # (H, W, 3) uint8 albedo in uv space
    units: SubjectActionUnits


@dataclass(frozen=True)
class Video:
    """One synthetic video's ground truth."""

    id: str
    subject: str
    expression: str
    kind: str
    style: str
    second_expression: str | None
    weights: np.ndarray  # (T, 6) per-expression intensity, fixed order
    activation: np.ndarray  # (T, A) mean of the two sides
    dense: np.ndarray  # (T, Vd, 3) head frame, local deformation without pose
    rotation: np.ndarray  # (T, 3, 3) head -> world
    translation: np.ndarray  # (T, 3) mm

    @property
    def intensity(self) -> np.ndarray:
        return self.weights.max(axis=1)

    @property
    def n_frames(self) -> int:
        return len(self.weights)


def make_subject(
    model: FaceModel,
    subject_id: str,
    sex: str,
    rng: np.random.Generator,
    texture_size: int,
    styles: dict[str, str] | None = None,
) -> Subject:
    """Draw one subject: identity, neutral face, performance traits, skin and texture."""
    identity = sample_identity(rng, sex)
    neutral = neutral_face(model, identity)
    performance = sample_performance(rng, styles)
    skin = sample_traits(rng, sex)
    texture = albedo_texture(model, skin, rng, size=texture_size)
    units = subject_action_units(measure_anatomy(model, neutral), rng)
    return Subject(subject_id, sex, identity, neutral, performance, skin, texture, units)


def _activations(
    subject: Subject, weights: np.ndarray, expressions: list[str], styles: list[str]
) -> tuple[np.ndarray, np.ndarray]:
    """Right and left activations (T, A) from per-expression weights (T, k)."""
    right = np.zeros((len(weights), len(AU_CODES)))
    left = np.zeros_like(right)
    for k, (expression, style) in enumerate(zip(expressions, styles, strict=True)):
        r, lft = subject.performance.apex(expression, style)
        right += weights[:, k : k + 1] * r
        left += weights[:, k : k + 1] * lft
    return right, left


def make_video(
    subject: Subject,
    expression: str,
    rng: np.random.Generator,
    preset: Preset,
    *,
    kind: str = "basic",
    second: str | None = None,
) -> Video:
    """One video of `subject` performing `expression` (and `second`, for probes)."""
    d = preset.durations
    if kind == "basic":
        w = timeline.basic_profile(rng, d)[:, None]
    elif kind == "transition":
        w = timeline.transition_profile(rng, d)
    else:
        w = timeline.blend_profile(rng, d)
    exprs = [expression] if kind == "basic" else [expression, second]
    styles = [subject.performance.styles[e] for e in exprs]
    right, left = _activations(subject, w, exprs, styles)
    n = len(w)
    extra = timeline.involuntary(rng, n, len(AU_CODES), FPS)
    right, left = right + extra, left + extra
    blink = timeline.blinks(rng, n, FPS)
    eye = AU_INDEX["AU43"]
    right[:, eye] = np.maximum(right[:, eye], blink)
    left[:, eye] = np.maximum(left[:, eye], blink)
    dense = np.stack(
        [subject.neutral + subject.units.displacement(right[t], left[t]) for t in range(n)]
    )
    rotation, translation = timeline.head_motion(rng, n, FPS, preset.head_motion)
    weights = np.zeros((n, len(EXPRESSIONS)))
    for k, e in enumerate(exprs):
        weights[:, EXPRESSIONS.index(e)] = w[:, k]
    suffix = "" if kind == "basic" else f"_{kind}_{second}"
    return Video(
        id=f"{subject.id}_{expression}{suffix}",
        subject=subject.id,
        expression=expression,
        kind=kind,
        style="+".join(styles),
        second_expression=second,
        weights=weights.astype(np.float32),
        activation=(0.5 * (right + left)).astype(np.float32),
        dense=dense.astype(np.float32),
        rotation=rotation.astype(np.float32),
        translation=translation.astype(np.float32),
    )


@dataclass(frozen=True)
class Plan:
    """What one preset and seed generate: subject ids and sexes, videos per subject."""

    preset: Preset
    seed: int

    def subject_seeds(self) -> list[np.random.SeedSequence]:
        return np.random.SeedSequence(self.seed).spawn(self.preset.n_subjects)

    def styles(self) -> list[dict[str, str]]:
        """Styles per subject, balanced: each style of an expression goes to every n-th
        subject, from a random start per expression (as a database would be designed)."""
        rng = np.random.default_rng(
            np.random.SeedSequence(self.seed).spawn(self.preset.n_subjects + 1)[-1]
        )
        start = {e: int(rng.integers(len(STYLES[e]))) for e in EXPRESSIONS}
        names = {e: list(STYLES[e]) for e in EXPRESSIONS}
        return [
            {e: names[e][(i + start[e]) % len(names[e])] for e in EXPRESSIONS}
            for i in range(self.preset.n_subjects)
        ]

    def n_videos(self) -> int:
        return self.preset.n_subjects * (len(EXPRESSIONS) + self.preset.probes_per_subject)

    def subject_ids(self) -> list[str]:
        width = max(2, len(str(self.preset.n_subjects)))
        return [f"S{i + 1:0{width}d}" for i in range(self.preset.n_subjects)]

    def to_json(self) -> str:
        """The plan as a file records it (the root attribute `synthetic_plan`)."""
        return json.dumps({"preset": asdict(self.preset), "seed": self.seed}, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> Plan:
        doc = json.loads(text)
        p = dict(doc["preset"])
        p["durations"] = timeline.Durations(**{k: tuple(v) for k, v in p["durations"].items()})
        p["head_motion"] = timeline.HeadMotion(**{k: tuple(v) for k, v in p["head_motion"].items()})
        return cls(Preset(**p), int(doc["seed"]))


def subjects(
    plan: Plan, model: FaceModel | None = None
) -> Iterator[tuple[Subject, np.random.SeedSequence]]:
    """The plan's subjects, one at a time, each with the seed of its videos."""
    model = model or generic_model()
    for sid, seq in zip(plan.subject_ids(), plan.subject_seeds(), strict=True):
        yield subject(plan, sid, model), seq.spawn(2)[1]


def subject(plan: Plan, subject_id: str, model: FaceModel | None = None) -> Subject:
    """One subject of the plan, drawn alone (the same as `subjects` draws it)."""
    ids = plan.subject_ids()
    if subject_id not in ids:
        raise KeyError(f"no subject {subject_id!r} in the plan")
    i = ids.index(subject_id)
    subject_seq = plan.subject_seeds()[i].spawn(2)[0]
    rng = np.random.default_rng(subject_seq)
    model = model or generic_model()
    return make_subject(
        model, subject_id, plan.preset.sex(i), rng, plan.preset.texture_size, plan.styles()[i]
    )


def videos(subject: Subject, seq: np.random.SeedSequence, preset: Preset) -> Iterator[Video]:
    """A subject's six basic videos, then its probe videos (transitions and blends)."""
    seqs = seq.spawn(len(EXPRESSIONS) + preset.probes_per_subject + 1)
    for expression, s in zip(EXPRESSIONS, seqs, strict=False):
        yield make_video(subject, expression, np.random.default_rng(s), preset)
    chooser = np.random.default_rng(seqs[-1])
    for k in range(preset.probes_per_subject):
        a, b = chooser.choice(len(EXPRESSIONS), size=2, replace=False)
        kind = "transition" if k % 2 == 0 else "blend"
        rng = np.random.default_rng(seqs[len(EXPRESSIONS) + k])
        yield make_video(subject, EXPRESSIONS[a], rng, preset, kind=kind, second=EXPRESSIONS[b])
