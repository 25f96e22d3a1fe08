"""Realism figures of synthetic subjects, comparable with a face model built from real scans.

Identity variation: RMS distance between two subjects' neutral faces after rigid alignment,
over the face area. Expression displacement: RMS (area-weighted) and maximum of apex minus
neutral. Difficulty: leave-one-subject-out 1-nearest-neighbour accuracy at apex frames, on raw
vertex positions and on each subject's own local deformation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gem3d.tools.face.pose import rigid_align

# Reference figures from ICT-FaceKit (light-stage scans): 100 identity modes, ARKit-style
# expression shapes combined to full-intensity expressions; RMS mm (and max for surprise).
ICT_IDENTITY_RMS = 5.4
ICT_EXPRESSION_RMS = {
    "anger": 2.5,
    "disgust": 7.0,
    "fear": 3.4,
    "sadness": 2.5,
    "happiness": 7.0,
    "surprise": 13.0,
}
ICT_SURPRISE_MAX = 40.0
BAND = 1.5  # ours must lie within this factor of the reference
KNN_BAND = (0.60, 0.85)  # local-deformation 1-NN accuracy band (real 4D data: 0.70-0.96)


def vertex_areas(V: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Area (Vd,) each vertex stands for: a quarter of each adjacent quad's area."""
    a, b, c, d = (V[quads[:, k]] for k in range(4))
    area = 0.5 * (
        np.linalg.norm(np.cross(b - a, c - a), axis=1)
        + np.linalg.norm(np.cross(c - a, d - a), axis=1)
    )
    out = np.zeros(len(V))
    for k in range(4):
        np.add.at(out, quads[:, k], area / 4)
    return out


def weighted_rms(d: np.ndarray, weights: np.ndarray) -> float:
    """Area-weighted RMS of displacement vectors (n, 3)."""
    return float(np.sqrt((weights * (d**2).sum(axis=1)).sum() / weights.sum()))


def identity_rms(neutrals: Sequence[np.ndarray], areas: np.ndarray) -> float:
    """Mean over subject pairs of the aligned, area-weighted RMS distance of neutral faces."""
    values = []
    for i in range(len(neutrals)):
        for j in range(i + 1, len(neutrals)):
            aligned = rigid_align(neutrals[i], neutrals[j], areas)
            values.append(weighted_rms(aligned - neutrals[j], areas))
    return float(np.mean(values)) if values else float("nan")


def nearest_neighbour_accuracy(
    features: np.ndarray, labels: np.ndarray, groups: np.ndarray
) -> float:
    """Leave-one-group-out 1-NN accuracy: each sample is classified by its nearest neighbour
    among the samples of the other groups (subjects)."""
    X = features.reshape(len(features), -1).astype(np.float64)
    sq = (X**2).sum(axis=1)
    d2 = sq[:, None] + sq[None, :] - 2 * X @ X.T
    d2[groups[:, None] == groups[None, :]] = np.inf
    return float(np.mean(labels[np.argmin(d2, axis=1)] == labels))


@dataclass
class RealismReport:
    identity_rms: float
    expression_rms: dict[str, float]
    expression_max: dict[str, float]
    knn_raw: float
    knn_local: float
    n_subjects: int
    n_apex_frames: int

    def checks(self) -> dict[str, bool]:
        """Each figure against its band."""

        def within(value: float, ref: float) -> bool:
            return ref / BAND <= value <= ref * BAND

        out = {"identity": within(self.identity_rms, ICT_IDENTITY_RMS)}
        out |= {
            f"{e} rms": within(v, ICT_EXPRESSION_RMS[e]) for e, v in self.expression_rms.items()
        }
        out["surprise max"] = within(self.expression_max.get("surprise", np.nan), ICT_SURPRISE_MAX)
        out["1-NN local"] = KNN_BAND[0] <= self.knn_local <= KNN_BAND[1]
        out["1-NN raw < local"] = self.knn_raw < self.knn_local - 0.1
        return out

    def format(self) -> str:
        lines = [
            f"realism figures over {self.n_subjects} subjects ({self.n_apex_frames} apex frames)",
            "",
        ]
        lines.append(f"{'figure':28s} {'ours':>8s} {'reference':>10s}  band")
        lines.append(
            f"{'identity RMS (mm)':28s} {self.identity_rms:8.2f} {ICT_IDENTITY_RMS:10.2f}  x{BAND}"
        )
        for e, v in self.expression_rms.items():
            lines.append(
                f"{e + ' apex RMS (mm)':28s} {v:8.2f} {ICT_EXPRESSION_RMS[e]:10.2f}  x{BAND}"
                f"   max {self.expression_max[e]:5.1f}"
            )
        surprise_max = self.expression_max.get("surprise", np.nan)
        lines.append(
            f"{'surprise apex max (mm)':28s} {surprise_max:8.1f} {ICT_SURPRISE_MAX:10.1f}  x{BAND}"
        )
        lines.append(
            f"{'1-NN raw positions':28s} {self.knn_raw:8.1%} {'':>10s}  clearly below local"
        )
        lines.append(f"{'1-NN local deformation':28s} {self.knn_local:8.1%} {'60-85%':>10s}")
        checks = self.checks()
        bad = [k for k, ok in checks.items() if not ok]
        lines += [
            "",
            "all figures inside their bands"
            if not bad
            else "OUTSIDE their bands: " + ", ".join(bad),
        ]
        return "\n".join(lines)
