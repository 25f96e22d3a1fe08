"""The fit's weights for scans (`scan_fit.scan_params`): a capture's, with the scan's dense
surface trusted further and a landmarks reference following its landmarks."""

from dataclasses import replace

from gem3d.tools.face.layout import FEATURE_NAMES
from gem3d.tools.register.params import RegistrationParams
from gem3d.tools.register.scan_fit import scan_params


def test_scans_trust_their_surface_and_pin_the_dense_meshs_coarse_vertices():
    capture = RegistrationParams()
    for layout in ("textured", "landmarks"):
        p = scan_params(layout)
        assert p.frame.surface_weight > capture.frame.surface_weight
        assert p.dense_steps > 1 and p.dense_pinned
        assert p.dense_smoothness < capture.dense_smoothness
        undone = replace(
            p, frame=capture.frame, dense_steps=1, dense_pinned=False, reference_tight=(),
            dense_smoothness=capture.dense_smoothness,
        )  # fmt: skip
        assert undone == capture  # nothing else differs


def test_a_landmarks_reference_follows_every_landmark_but_the_brows():
    assert scan_params("textured").reference_tight == ()  # a hand annotation: loosely
    loose = set(FEATURE_NAMES) - set(scan_params("landmarks").reference_tight)
    assert loose == {
        f"{side}_brow_{k}" for side in ("right", "left") for k in ("inner", "mid", "outer")
    }
