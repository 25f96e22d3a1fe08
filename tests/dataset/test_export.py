import numpy as np
import pymeshlab
import pytest
from PIL import Image

from gem3d.dataset.example import grid_mesh
from gem3d.dataset.export import write_mesh, write_png


@pytest.mark.parametrize("suffix", [".ply", ".obj"])
def test_mesh_round_trips_through_pymeshlab(tmp_path, suffix):
    V, F = grid_mesh(4)
    V[:, 2] = np.arange(len(V))
    path = write_mesh(tmp_path / f"m{suffix}", V, F)
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(path))
    m = ms.current_mesh()
    assert m.vertex_number() == 16
    assert np.allclose(np.sort(m.vertex_matrix()[:, 2]), np.arange(16))
    assert m.face_number() == 2 * len(F)  # meshlab holds quads as faux-edged triangle pairs
    assert not list(tmp_path.glob(".*partial*"))


def test_bad_meshes_are_refused(tmp_path):
    V, F = grid_mesh(3)
    with pytest.raises(ValueError, match="format"):
        write_mesh(tmp_path / "m.stl", V, F)
    V[0, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        write_mesh(tmp_path / "m.ply", V, F)
    with pytest.raises(ValueError, match="indices"):
        write_mesh(tmp_path / "m.ply", grid_mesh(3)[0], F + 100)


def test_png(tmp_path):
    image = np.random.default_rng(0).integers(0, 256, (5, 7, 3), dtype=np.uint8)
    write_png(tmp_path / "x.png", image)
    assert np.array_equal(np.asarray(Image.open(tmp_path / "x.png")), image)
    with pytest.raises(ValueError):
        write_png(tmp_path / "y.png", image.astype(np.float32))
