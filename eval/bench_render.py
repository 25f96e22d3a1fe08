"""Speed benchmark of the software rasteriser against Embree ray casting (embreex).

A smooth, bumpy half-ellipsoid "head" (about 100 x 140 mm, 60 mm deep, its rim 500 mm
from a 640 x 480 camera, covering about a third of the frame) as a quad grid of
60 x 81 = 4860 vertices / 9440 triangles is rendered into depth and triangle buffers
by :func:`gem3d.tools.face.render.rasterize` and by casting one Embree ray through every pixel
centre of the same camera, against the same triangles. The peer's depth doubles as a
correctness oracle: both must agree wherever both hit.

Both run on one core: the process is pinned to a single CPU for the run (Embree's TBB
pool and numba then get one core), and our kernels are not parallel anyway.

Usage::

    from gem3d.eval import bench_render
    print(bench_render.format_report(bench_render.run()))
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable

import numpy as np

from gem3d.tools.face.render import Camera, rasterize, render, triangulate

GRID_COLS, GRID_ROWS = 60, 81  # 4860 vertices, 59 x 80 = 4720 quads


def head_mesh(cols: int = GRID_COLS, rows: int = GRID_ROWS) -> tuple[np.ndarray, ...]:
    """A smooth bumpy half-ellipsoid facing the camera, as a quad grid.

    Parameters
    ----------
    cols, rows : int
        Grid size in vertices.

    Returns
    -------
    vertices : (cols * rows, 3) float32
        Camera frame, mm: semi-axes 50 (x) and 70 (y), 60 mm deep, rim at z = 500.
    faces : ((cols - 1) * (rows - 1), 4) int32
        Quads.
    uv : (cols * rows, 2) float32
        Texture coordinates in [0, 1]^2, v = 0 at the bottom (chin).
    """
    s, t = np.meshgrid(np.linspace(-1, 1, cols), np.linspace(-1, 1, rows))
    # Square -> disk map keeps a regular quad grid with every vertex inside the rim.
    dx = s * np.sqrt(1.0 - 0.5 * t**2)
    dy = t * np.sqrt(1.0 - 0.5 * s**2)
    x, y = 50.0 * dx, 70.0 * dy
    r2 = np.clip(dx**2 + dy**2, 0.0, 1.0)
    bumps = 2.5 * np.sin(x / 7.0) * np.cos(y / 9.0) * (1.0 - r2)
    z = 500.0 - (60.0 + bumps) * np.sqrt(1.0 - r2)
    vertices = np.stack([x, y, z], -1).reshape(-1, 3).astype(np.float32)
    k = np.arange(rows * cols).reshape(rows, cols)
    faces = (
        np.stack([k[:-1, :-1], k[:-1, 1:], k[1:, 1:], k[1:, :-1]], -1)
        .reshape(-1, 4)
        .astype(np.int32)
    )
    uv = np.stack([(s + 1) / 2, 1 - (t + 1) / 2], -1).reshape(-1, 2).astype(np.float32)
    return vertices, faces, uv


def bench_camera() -> Camera:
    """The benchmark's 640 x 480 camera (square pixels, f = 1500 px)."""
    return Camera(fx=1500.0, fy=1500.0, cx=319.5, cy=239.5, width=640, height=480)


def checker_texture(size: int = 512, cells: int = 16) -> np.ndarray:
    """A two-tone checkerboard albedo, (size, size, 3) uint8."""
    ii, jj = np.indices((size, size)) * cells // size
    odd = (ii + jj) % 2 == 1
    tex = np.empty((size, size, 3), np.uint8)
    tex[odd] = (230, 190, 160)
    tex[~odd] = (90, 60, 50)
    return tex


class EmbreePeer:
    """Depth and triangle buffers by Embree ray casting through every pixel centre.

    Parameters
    ----------
    camera : Camera
    """

    def __init__(self, camera: Camera) -> None:
        from embreex import rtcore_scene  # noqa: F401  (fail early if absent)

        self.camera = camera
        d = camera.rays(camera.pixel_centres().reshape(-1, 2)).astype(np.float32)
        self.directions = np.ascontiguousarray(d)  # z = 1, so Embree's t is depth
        self.origins = np.zeros_like(self.directions)
        self.scene = None

    def build(self, vertices: np.ndarray, triangles: np.ndarray) -> None:
        """(Re)build the BVH for this frame's triangles."""
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        self.scene = rtcore_scene.EmbreeScene()
        corners = np.ascontiguousarray(np.asarray(vertices, np.float32)[triangles])
        self._mesh = TriangleMesh(self.scene, corners)

    def cast(self) -> tuple[np.ndarray, np.ndarray]:
        """Cast all pixel rays; returns depth (H, W) float32 (inf empty), triangle int32."""
        out = self.scene.run(self.origins, self.directions, output=1)
        h, w = self.camera.height, self.camera.width
        tri = out["primID"].reshape(h, w)
        depth = np.where(tri >= 0, out["tfar"].reshape(h, w), np.inf).astype(np.float32)
        return depth, tri


def _median_ms(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def run(repeat: int = 20) -> dict:
    """Time our rasteriser against Embree on the benchmark head mesh.

    Parameters
    ----------
    repeat : int
        Timed runs per measurement (after one warm-up run); medians are reported.

    Returns
    -------
    dict
        ``mesh`` (vertices, quads, triangles, covered pixels), ``camera``, ``ours_ms``
        (``rasterize``: depth+triangle+barycentric buffers), ``ours_render_ms`` (full
        textured and shaded ``render``), and, if embreex is installed, ``peer`` (name,
        version), ``peer_cast_ms`` (rays only, BVH prebuilt), ``peer_build_cast_ms`` (BVH
        build + rays: the per-frame cost for a deforming mesh), the ratios peer/ours, and
        the agreement: ``max_depth_diff_mm`` and ``median_depth_diff_mm`` over pixels both
        hit, ``coverage_mismatch`` (pixels hit by one only), ``same_triangle_fraction``.
        ``threads`` says how the run was confined to one core.
    """
    pinned = None
    if hasattr(os, "sched_getaffinity"):
        pinned = os.sched_getaffinity(0)
        os.sched_setaffinity(0, {min(pinned)})
    try:
        return _run(repeat, pinned)
    finally:
        if pinned is not None:
            os.sched_setaffinity(0, pinned)


def _run(repeat: int, pinned: set[int] | None) -> dict:
    vertices, faces, uv = head_mesh()
    camera = bench_camera()
    texture = checker_texture()
    tris, _ = triangulate(faces)

    def ours() -> object:
        return rasterize(vertices, faces, camera)

    def ours_full() -> object:
        return render(vertices, faces, camera, uv=uv, texture=texture)

    r = ours()  # warm-up (JIT compile or cache load)
    ours_full()
    result: dict = {
        "mesh": {
            "vertices": len(vertices),
            "quads": len(faces),
            "triangles": len(tris),
            "covered_pixels": int(r.mask.sum()),
            "coverage_fraction": float(r.mask.mean()),
        },
        "camera": {"width": camera.width, "height": camera.height, "fx": camera.fx},
        "repeat": repeat,
        "threads": "process pinned to 1 CPU" if pinned is not None else "not pinned",
        "python": platform.python_version(),
        "ours_ms": _median_ms(ours, repeat),
        "ours_render_ms": _median_ms(ours_full, repeat),
    }
    try:
        import embreex
    except ImportError:
        result["peer"] = None
        return result
    peer = EmbreePeer(camera)
    peer.build(vertices, tris)
    depth_p, tri_p = peer.cast()  # warm-up
    result["peer"] = {"name": "embreex (Embree 4)", "version": _version("embreex", embreex)}
    result["peer_cast_ms"] = _median_ms(peer.cast, repeat)

    def build_cast() -> object:
        peer.build(vertices, tris)
        return peer.cast()

    result["peer_build_cast_ms"] = _median_ms(build_cast, repeat)
    result["ratio_cast"] = result["peer_cast_ms"] / result["ours_ms"]
    result["ratio_build_cast"] = result["peer_build_cast_ms"] / result["ours_ms"]
    both = r.mask & (tri_p >= 0)
    diff = np.abs(r.depth[both].astype(np.float64) - depth_p[both])
    result["pixels_both_hit"] = int(both.sum())
    result["max_depth_diff_mm"] = float(diff.max()) if diff.size else float("nan")
    result["median_depth_diff_mm"] = float(np.median(diff)) if diff.size else float("nan")
    result["coverage_mismatch"] = int((r.mask != (tri_p >= 0)).sum())
    result["same_triangle_fraction"] = float((r.triangle[both] == tri_p[both]).mean())
    return result


def _version(dist: str, module: object) -> str:
    try:
        from importlib.metadata import version

        return version(dist)
    except Exception:
        return str(getattr(module, "__version__", "unknown"))


def _peer_ratios(result: dict) -> str:
    if not result.get("peer"):
        return "peer: embreex not installed"
    return (
        f"Embree peer/ours {result['ratio_cast']:.1f}x cast only, "
        f"{result['ratio_build_cast']:.1f}x BVH build + cast"
    )


def headline(result: dict) -> list[dict]:
    """Our rasteriser against Embree ray casting, and the full textured render (no targets)."""
    return [
        {
            "figure": "rasterize (depth+triangle+bary)",
            "value": f"{result['ours_ms']:.2f} ms/frame",
            "target": "",
            "ratio": _peer_ratios(result),
            "met": None,
        },
        {
            "figure": "render (textured, shaded)",
            "value": f"{result['ours_render_ms']:.2f} ms/frame",
            "target": "",
            "ratio": "",
            "met": None,
        },
    ]


def format_report(result: dict) -> str:
    """A short human-readable report of :func:`run`'s result.

    Parameters
    ----------
    result : dict
        As returned by :func:`run`.

    Returns
    -------
    str
    """
    m, c = result["mesh"], result["camera"]
    lines = [
        f"render benchmark: {m['vertices']} vertices, {m['quads']} quads "
        f"({m['triangles']} triangles), {c['width']}x{c['height']}, "
        f"{m['covered_pixels']} px covered ({100 * m['coverage_fraction']:.0f}%), "
        f"median of {result['repeat']}, {result['threads']}",
        f"  ours  rasterize (depth+triangle+bary)     {result['ours_ms']:8.2f} ms/frame",
        f"  ours  render (textured, shaded)           {result['ours_render_ms']:8.2f} ms/frame",
    ]
    peer = result.get("peer")
    if not peer:
        lines.append("  peer: embreex not installed (pip install embreex)")
        return "\n".join(lines)
    lines += [
        f"  peer  {peer['name']} {peer['version']}, cast only      "
        f"{result['peer_cast_ms']:8.2f} ms/frame  (peer/ours {result['ratio_cast']:.1f}x)",
        f"  peer  BVH build + cast                    {result['peer_build_cast_ms']:8.2f} "
        f"ms/frame  (peer/ours {result['ratio_build_cast']:.1f}x)",
        f"  agreement over {result['pixels_both_hit']} px hit by both: max |dz| "
        f"{result['max_depth_diff_mm']:.2e} mm, median {result['median_depth_diff_mm']:.2e} "
        f"mm; coverage mismatch {result['coverage_mismatch']} px; same triangle "
        f"{100 * result['same_triangle_fraction']:.2f}%",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    print(format_report(run()))
