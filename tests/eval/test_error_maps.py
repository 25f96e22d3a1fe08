"""Error maps: a perfect fit is cold everywhere, an error shows hot where it is."""

import numpy as np

from gem3d.eval.error_maps import COLUMNS, ERROR_SCALE_MM, error_colours, error_sheet
from gem3d.tools.face.topology import generic_model
from gem3d.tools.synth.preview import TILE


def _hot(tile: np.ndarray) -> np.ndarray:
    """Pixels coloured as errors of half the scale or more (red over blue, shading aside)."""
    t = tile.astype(int)
    return (t[..., 0] > t[..., 2] + 40) & (t[..., 0] > 60)


def _error_tiles(sheet: np.ndarray, row: int) -> tuple[np.ndarray, np.ndarray]:
    """The 'error at apex' and 'RMS error' tiles of a row (the labels are top and left)."""
    header = sheet.shape[0] - 2 * TILE[0]
    margin = sheet.shape[1] - len(COLUMNS) * TILE[1]
    top = header + row * TILE[0]
    tiles = sheet[top : top + TILE[0], margin:].reshape(TILE[0], len(COLUMNS), TILE[1], 3)
    return tiles[:, 1], tiles[:, 2]


def test_the_scale_runs_from_cold_to_hot():
    cold, hot = error_colours(np.array([0.0, ERROR_SCALE_MM]))
    assert cold[2] > cold[0] and hot[0] > hot[2]


def test_an_error_shows_where_it_is(registered_video):
    perfect = registered_video(np.random.default_rng(0))
    faulty = registered_video(np.random.default_rng(0))
    model = generic_model()
    mouth = np.asarray(model.dense_regions["mouth"])
    faulty.dense = faulty.dense.copy()
    faulty.dense[:, mouth, 2] += 8.0  # the mouth 8 mm off (toward the camera) in every frame
    sheet = error_sheet([perfect, faulty])
    assert sheet.ndim == 3 and sheet.shape[2] == 3 and sheet.dtype == np.uint8
    at_apex, rms = _error_tiles(sheet, 0)
    assert not _hot(at_apex).any() and not _hot(rms).any()
    at_apex, rms = _error_tiles(sheet, 1)
    hot = _hot(at_apex)
    assert hot.sum() > 100 and _hot(rms).sum() > 100
    rows = np.flatnonzero(hot.any(axis=1))
    assert rows.mean() > TILE[0] / 2  # the mouth: in the tile's lower half
