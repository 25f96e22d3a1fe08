"""The fit's weights for scans of other scanners (textured and landmarks layouts): where they
differ from a capture's, and why.

A capture's range data are stripes, decoded where the projector's code reads: the coarse fit
keeps the reference's shape between them and the dense refinement smooths over the gaps. A
scanner's mesh is a dense surface wherever it saw the face (~1 mm apart, noise ~0.2 mm), so
it is trusted further:

- the coarse vertices are drawn onto its tangent planes with `SURFACE_WEIGHT` (a capture's:
  1) against the reference's local similarity: the neutral shape model, learned from
  synthetic faces with flatter noses, otherwise holds a real nose back (on the real test
  scan, coarse nose vertices 1.9 mm median off the scan, the cheeks' 0.4 mm);
- the dense mesh is drawn onto it `DENSE_STEPS` times, each from the last, with a quarter of
  a capture's smoothness (`DENSE_SMOOTHNESS`): one draw goes 1 / (1 + dense_prior) of the
  way, less on a curved nose;
- the dense mesh's coarse vertices stay where the coarse fit put them (`dense_pinned`): the
  refinement's smoothness otherwise carries each coarse vertex along with the dense skin
  around it, which bulges out of the flat coarse quads (up to 3.2 mm apart on the real scan);
- a landmarks-layout video's reference frame follows its landmarks as every later frame does
  (`reference_tight`), not loosely as a capture's hand annotation: where the shape model puts
  its feature points is not on them (4 mm median on the real scan, 3 mm after the fit). All
  but the brows: iBUG's and BU-4DFE's brow points run along the eyebrow to its ends, the
  model's lie on the orbital rim above the eye, and pulled onto the others' brows the mesh
  folds at their outer ends (on the real scan the eyebrow's ends lie 8-9 mm from them).

A fit given its own `RegistrationParams` (`ScanOptions.fit`) uses those as they are.
"""

from __future__ import annotations

from dataclasses import replace

from gem3d.tools.face.layout import FEATURE_NAMES

from .params import RegistrationParams

SURFACE_WEIGHT = 20.0  # a coarse vertex drawn onto the scan's tangent plane (an edge: 1)
DENSE_STEPS = 6  # draws of the dense mesh onto the scan, each from the last
DENSE_SMOOTHNESS = 0.5  # the dense refinement's Laplacian weight (a capture's: 2)
#: The feature points a landmarks-layout reference frame follows as every later frame.
LANDMARKS_TIGHT = tuple(name for name in FEATURE_NAMES if "brow" not in name)


def scan_params(layout: str) -> RegistrationParams:
    """The fit's weights for a scanned video of `layout` ("textured", "landmarks"): a
    capture's defaults, with the changes the module docstring gives."""
    base = RegistrationParams()
    return replace(
        base,
        frame=replace(base.frame, surface_weight=SURFACE_WEIGHT),
        dense_steps=DENSE_STEPS,
        dense_smoothness=DENSE_SMOOTHNESS,
        dense_pinned=True,
        reference_tight=LANDMARKS_TIGHT if layout == "landmarks" else (),
    )
