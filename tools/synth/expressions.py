"""The six basic expressions as action-unit patterns, each in at least two styles.

Patterns follow FACS/EMFACS prototypes; expressions share units as FACS says (fear and surprise
share AU1+2+5 and the open jaw; anger and disgust share AU4 and the raised upper lip).
Activations are at the apex of a full-intensity performance.
"""

from __future__ import annotations

from gem3d.dataset.schema import EXPRESSIONS

STYLES: dict[str, dict[str, dict[str, float]]] = {
    "anger": {
        "pressed_lips": {"AU4": 1.0, "AU5": 0.6, "AU7": 0.8, "AU23": 0.8, "AU24": 0.9, "AU17": 0.4},
        "open_mouth": {
            "AU4": 1.0,
            "AU5": 0.7,
            "AU7": 0.7,
            "AU10": 0.6,
            "AU25": 0.7,
            "AU26": 0.25,
            "AU20": 0.3,
        },
    },
    "disgust": {
        "nose_wrinkle": {
            "AU9": 1.0,
            "AU10": 0.8,
            "AU15": 0.6,
            "AU17": 0.7,
            "AU4": 0.6,
            "AU6": 0.6,
            "AU7": 0.5,
        },
        "upper_lip_raise": {
            "AU10": 1.0,
            "AU9": 0.6,
            "AU16": 0.8,
            "AU25": 0.9,
            "AU26": 0.5,
            "AU4": 0.6,
            "AU20": 0.3,
        },
    },
    "fear": {
        "open_mouth": {
            "AU1": 1.0,
            "AU2": 0.6,
            "AU4": 0.6,
            "AU5": 1.0,
            "AU20": 0.7,
            "AU25": 0.6,
            "AU26": 0.3,
        },
        "stretched_lips": {
            "AU1": 1.0,
            "AU2": 0.5,
            "AU4": 0.7,
            "AU5": 0.9,
            "AU7": 0.3,
            "AU20": 1.0,
            "AU25": 0.4,
        },
    },
    "sadness": {
        "pout": {"AU1": 1.0, "AU4": 0.6, "AU15": 1.0, "AU17": 0.8},
        "droop": {"AU1": 0.8, "AU4": 0.4, "AU15": 0.8, "AU43": 0.3, "AU25": 0.2},
    },
    "happiness": {
        "closed_smile": {"AU6": 0.8, "AU12": 1.0},
        "open_laugh": {"AU6": 1.0, "AU12": 1.0, "AU25": 1.0, "AU26": 0.7},
    },
    "surprise": {
        "jaw_drop": {"AU1": 1.0, "AU2": 1.0, "AU5": 1.0, "AU25": 1.0, "AU26": 1.0, "AU27": 0.3},
        "closed_mouth": {"AU1": 1.0, "AU2": 1.0, "AU5": 1.0, "AU25": 0.3},
    },
}


def style_names(expression: str) -> tuple[str, ...]:
    """The styles of an expression; raises KeyError with the known names otherwise."""
    if expression not in STYLES:
        raise KeyError(f"unknown expression name {expression!r} (one of {', '.join(EXPRESSIONS)})")
    return tuple(STYLES[expression])
