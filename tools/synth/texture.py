"""Per-subject albedo textures in the generic model's uv space.

A texture is painted in the flattened frontal plane (`uv_to_plane`, mm) of the texel
grid, anchored on the plane positions of the model's 22 feature points and on its
openings (the eye holes and the lip slit, from `boundary_loops`), so it follows the
topology. Layers, bottom to top:

* skin: a two-chromophore model (`skin_reflectance`: optical densities of melanin and
  of haemoglobin, which the melanin screens, add per channel) with melanin and
  haemoglobin maps that vary at several scales (blotches, mottling,
  cheek flush, a redder nose tip, periorbital darkening, freckles, moles) times a fine
  detail map (pores, mottling);
* lips: the vermilion between the outer lip contours through the lip feature points,
  redder, with vertical lip lines, a dark lip line and darker commissures;
* nose: a darker alar crease around each wing and dark nostrils under the tip;
* stubble (some male subjects): a faint beard shadow with follicle dots;
* eyebrows: a band through the three brow feature points filled with hair strands;
* eyes: the openings dark, a dark upper lash line with lashes, a fainter lower one and
  a lid crease.

Every layer has smooth edges, and every random choice comes from the caller's
generator, so a texture is a function of (model, traits, generator state).

Texel ``(r, c)`` of a ``size x size`` texture has its centre at
``u = (c + 0.5) / size``, ``v = 1 - (r + 0.5) / size`` (v = 0 at the bottom row), the
convention of `gem3d.tools.face.render` and of the capture simulator.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from gem3d.tools.face.topology import FaceModel

from .skin_colour import (
    LIP_MELANIN,
    LIP_SCALE,
    SkinTraits,
    skin_reflectance,
    srgb_lut,
    srgb_to_linear,
)
from .texture_shapes import (
    Grid,
    Landmarks,
    along,
    arch,
    gauss,
    inside,
    noise,
    over,
    polyline_distance,
    rotate,
    splat,
    step,
    strands,
)

_EYE_LIN = np.array([0.010, 0.007, 0.007])  # the eye openings (seen as shadowed eyes)
_NOSTRIL_LIN = np.array([0.025, 0.014, 0.012])


class _Painter:
    """The maps of one texture: chromophores, detail, and layers over the skin."""

    def __init__(self, model: FaceModel, traits: SkinTraits, rng: np.random.Generator, size: int):
        self.g = Grid.build(size)
        self.lm = Landmarks.build(model)
        self.t = traits
        self.rng = rng
        self.shape = (size, size)
        self.X, self.Y = np.meshgrid(self.g.x.astype(np.float32), self.g.y.astype(np.float32))
        f32 = np.float32
        self.melanin = np.full(self.shape, traits.melanin, f32)
        self.haemoglobin = np.full(self.shape, traits.haemoglobin, f32)
        self.detail = np.ones(self.shape, f32)  # multiplies the skin's reflectance
        self.late = np.ones(self.shape, f32)  # multiplies skin and lips (creases, lip line)
        self.lip_alpha = np.zeros(self.shape, f32)
        self.lip_colour = np.zeros(self.shape + (3,), f32)
        self.layers: list[tuple[np.ndarray, np.ndarray]] = []  # (alpha, linear colour)

    def mm(self, sigma: float) -> float:
        """Texels of a length in mm."""
        return sigma * self.g.px_per_mm

    def blob(self, field: np.ndarray, c, sx: float, sy: float, amplitude: float) -> None:
        """Add a Gaussian of peak `amplitude` at plane point c (sigmas in mm) to a map."""
        win, X, Y = self.g.window(
            (c[0] - 3.5 * sx, c[1] - 3.5 * sy), (c[0] + 3.5 * sx, c[1] + 3.5 * sy)
        )
        field[win] += amplitude * gauss(X, Y, c, sx, sy)

    def spots(self, n: int, lo, hi, accept, sigma_mm: float, amplitude: np.ndarray):
        """Gaussian spots of peak `amplitude` at n random plane points where `accept`."""
        rng = self.rng
        pts = rng.uniform(lo, hi, (n, 2))
        keep = rng.random(n) < accept(pts[:, 0], pts[:, 1])
        pts, amplitude = pts[keep], amplitude[keep]
        img = splat(self.shape, self.g.pixel(pts), amplitude)
        sigma = max(self.mm(sigma_mm), 0.6)
        return ndimage.gaussian_filter(img, sigma) * (2.0 * np.pi * sigma**2)

    # -- skin ---------------------------------------------------------------------------

    def skin(self) -> None:
        t, p, rng, X, Y = self.t, self.lm.points, self.rng, self.X, self.Y
        b = t.blotchiness
        # uneven tone: pigment and blood vary at several scales
        blotches = 0.07 * noise(rng, self.shape, self.mm(16))
        blotches += 0.04 * noise(rng, self.shape, self.mm(4))
        self.melanin *= np.exp(b * blotches)
        blotches = 0.25 * noise(rng, self.shape, self.mm(8))
        blotches += 0.10 * noise(rng, self.shape, self.mm(2))
        self.haemoglobin *= np.exp(b * blotches)
        eye_y = 0.5 * (p["right_upper_lid"][1] + p["right_lower_lid"][1])
        wing = p["left_nose_wing"]
        for side in ("right", "left"):
            lid = p[f"{side}_upper_lid"]
            cheek = (1.25 * lid[0], eye_y + 0.7 * (wing[1] - eye_y))
            self.blob(self.haemoglobin, cheek, 13.0, 10.0, t.flush)
        tip, chin = p["nose_tip"], p["chin"]
        mouth = 0.5 * (p["upper_lip"] + p["lower_lip"])
        self.blob(self.haemoglobin, tip, 7.0, 6.0, 0.22)
        self.blob(self.haemoglobin, (chin[0], 0.5 * (chin[1] + mouth[1])), 14.0, 10.0, 0.08)
        self.blob(self.melanin, mouth, 26.0, 16.0, 0.08 * t.melanin)

        # fine grain and pores everywhere; large sebaceous pores on the nose; a dimpled chin
        self.detail *= np.exp(0.03 * noise(rng, self.shape, self.mm(0.35)))
        self.melanin *= np.exp(0.04 * noise(rng, self.shape, self.mm(1.0)))
        lo, hi = (self.g.x[0], self.g.y[-1]), (self.g.x[-1], self.g.y[0])
        n = int(0.6 * (hi[0] - lo[0]) * (hi[1] - lo[1]))
        pores = self.spots(n, lo, hi, self._pore_map, 0.15, rng.uniform(0.3, 1.0, n))
        self.detail *= np.exp(-(0.05 + 0.12 * t.pores) * pores)
        nw = abs(p["left_nose_wing"][0] - tip[0])
        box = (tip[0] - 1.6 * nw, tip[1] - 0.6 * nw), (tip[0] + 1.6 * nw, tip[1] + 2.5 * nw)
        n = int(0.6 * (box[1][0] - box[0][0]) * (box[1][1] - box[0][1]))
        nose_pores = self.spots(n, *box, self._nose_map, 0.22, rng.uniform(0.3, 1.0, n))
        self.detail *= np.exp(-(0.08 + 0.15 * t.pores) * nose_pores)
        win, X, Y = self.g.window(*box)
        grain = noise(rng, X.shape, self.mm(0.3)) * self._nose_map(X, Y)
        self.detail[win] *= np.exp((0.04 + 0.04 * t.pores) * grain)
        win, X, Y = self.g.window((chin[0] - 45, chin[1] - 35), (chin[0] + 45, chin[1] + 35))
        chin_w = gauss(X, Y, chin, 14.0, 10.0)
        self.detail[win] *= np.exp(0.11 * chin_w * noise(rng, X.shape, self.mm(0.4)))

        # freckles over the nose and cheeks (and some on the forehead); moles anywhere
        n = int(rng.poisson(1200 * t.freckles))
        freckles = self.spots(
            n,
            (-75.0, -80.0),
            (75.0, 60.0),
            self._freckle_map,
            0.55,
            rng.uniform(0.25, 1.0, n) * rng.choice([1.0, 1.8], n, p=[0.8, 0.2]),
        )
        self.melanin += (0.4 + 0.5 * t.melanin) * freckles
        for _ in range(t.moles):
            for _try in range(20):
                c = rng.uniform((-65.0, -105.0), (65.0, 55.0))
                if min(np.hypot(*(q - c)) for q in p.values()) > 5.0:
                    break
            sigma, strength = rng.uniform(0.5, 1.1), rng.uniform(0.8, 1.6)
            self.blob(self.melanin, c, sigma, sigma, strength * (0.6 + 0.5 * t.melanin))

    def _pore_map(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        p = self.lm.points
        tip, chin = p["nose_tip"], p["chin"]
        w = 0.35 + 0.5 * gauss(x, y, tip, 9.0, 8.0)
        w += 0.3 * gauss(x, y, (0.0, 0.5 * (p["left_brow_mid"][1] + 70.0)), 40.0, 15.0)
        w += 0.3 * gauss(x, y, (chin[0], chin[1] + 12.0), 16.0, 12.0)
        for side in ("right", "left"):
            wing = p[f"{side}_nose_wing"]
            w += 0.3 * gauss(x, y, (wing[0] * 1.8, wing[1] + 8.0), 12.0, 12.0)
        return np.clip(w, 0.0, 1.0)

    def _nose_map(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        p = self.lm.points
        tip, wing = p["nose_tip"], p["left_nose_wing"]
        nw = abs(wing[0] - tip[0])
        w = gauss(x, y, tip + (0.0, 0.2 * nw), 0.5 * nw, 0.6 * nw)
        for side in ("right", "left"):
            w += 0.8 * gauss(x, y, p[f"{side}_nose_wing"], 0.35 * nw, 0.35 * nw)
        return np.clip(w, 0.0, 1.0)

    def _freckle_map(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        p = self.lm.points
        tip, bridge_y = p["nose_tip"], 0.5 * p["nose_tip"][1]
        w = 0.9 * gauss(x, y, (0.0, bridge_y), 12.0, 14.0)
        w += 0.15 * gauss(x, y, (0.0, 45.0), 45.0, 20.0) + 0.08
        for side in ("right", "left"):
            lid = p[f"{side}_lower_lid"]
            w += 0.8 * gauss(x, y, (1.1 * lid[0], 0.5 * (lid[1] + tip[1])), 14.0, 11.0)
        return np.clip(w, 0.0, 1.0)

    # -- eyes ---------------------------------------------------------------------------

    def eyes(self) -> None:
        t, p, rng = self.t, self.lm.points, self.rng
        opening = np.zeros(self.shape)
        lash_line = np.zeros(self.shape)
        roots, dirs, lengths, bends = [], [], [], []
        for side, sgn in (("right", -1.0), ("left", 1.0)):
            loop, upper, lower = self.lm.eyes[side]
            inner, outer = upper[0], upper[-1]
            height = p[f"{side}_upper_lid"][1] - p[f"{side}_lower_lid"][1]
            # the upper lash line runs on past the outer corner, a little upward
            out = outer - upper[-2]
            wing = (
                outer
                + 0.25 * height * rotate((out / np.hypot(*out))[None], np.array([0.3 * sgn]))[0]
            )
            upper_ext = np.vstack([upper, wing])
            t_outer = 1.0 - np.hypot(*(wing - outer)) / np.sum(
                np.hypot(*np.diff(upper_ext, axis=0).T)
            )

            win, X, Y = self.g.window(loop.min(0) - 1.4 * height, loop.max(0) + 1.4 * height)
            d, _ = polyline_distance(X, Y, loop, closed=True)
            signed = np.where(inside(X, Y, loop), -d, d)
            du, tu = polyline_distance(X, Y, upper_ext, closed=False)
            dl, tl = polyline_distance(X, Y, lower, closed=False)
            above = (du < dl) & (signed > 0)
            below = (dl <= du) & (signed > 0)
            opening[win] = np.maximum(opening[win], step(signed, 0.12))

            taper = np.clip((1.0 - tu) / (1.0 - t_outer), 0.0, 1.0)
            w_up = (0.25 + 0.45 * np.minimum(tu, t_outer)) * np.where(tu > t_outer, taper, 1.0)
            w_lo = 0.22 + 0.1 * tl
            line = np.maximum(0.92 * step(du - w_up, 0.18), 0.4 * step(dl - w_lo, 0.15))
            lash_line[win] = np.maximum(lash_line[win], line)

            crease_d = 0.72 * height
            lid_arch = arch(tu / t_outer, 0.7)
            crease = np.exp(-0.5 * ((du - crease_d) / (0.1 * height)) ** 2) * lid_arch * above
            lid = step(du - crease_d, 1.0) * above
            under = np.exp(-0.5 * ((dl - 0.5 * height) / (0.3 * height)) ** 2) * below
            under *= arch(tl, 0.5)
            self.melanin[win] *= 1.0 + 0.06 * lid + 0.45 * t.under_eye * under
            self.melanin[win] += (0.08 + 0.15 * t.melanin) * crease
            self.haemoglobin[win] += 0.12 * lid + 0.15 * t.under_eye * under
            self.late[win] *= 1.0 - 0.07 * crease
            # pink, slightly shadowed inner canthus
            canthus = gauss(X, Y, inner, 0.18 * height, 0.18 * height) * (signed > 0)
            self.haemoglobin[win] += 0.6 * canthus

            # lashes: upper ones denser and longer toward the outer corner, curling up
            n = int(rng.integers(80, 120))
            s = 0.05 + 0.95 * rng.random(n) ** 0.8
            base, tangent = along(upper, s)
            normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
            normal *= np.sign(normal[:, 1:2] + 1e-9)  # away from the opening: up
            tilt = np.deg2rad(10.0 + 45.0 * s)[:, None]  # toward the outer corner
            roots.append(base + 0.15 * normal)
            dirs.append(np.cos(tilt) * normal + np.sin(tilt) * tangent)
            lengths.append(rng.uniform(0.15, 0.3, n) * height * (0.6 + 0.6 * s))
            bends.append(np.column_stack([np.zeros(n), 0.25 * lengths[-1]]))
            n = int(rng.integers(30, 50))
            s = 0.15 + 0.85 * rng.random(n)
            base, tangent = along(lower, s)
            normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
            normal *= -np.sign(normal[:, 1:2] + 1e-9)  # down
            roots.append(base + 0.1 * normal)
            tilt = np.deg2rad(25.0 * s)[:, None]
            dirs.append(np.cos(tilt) * normal + np.sin(tilt) * tangent)
            lengths.append(rng.uniform(0.06, 0.14, n) * height)
            bends.append(np.zeros((n, 2)))
        cover = strands(
            self.g,
            np.vstack(roots),
            np.vstack(dirs),
            np.concatenate(lengths),
            0.09,
            np.vstack(bends),
            samples=12,
        )
        lash = np.maximum(lash_line, 1.0 - np.exp(-1.5 * cover))
        lash_colour = srgb_to_linear(np.asarray(t.brow_rgb)) * 0.45
        self.layers.append((lash, lash_colour))
        self.layers.append((opening, _EYE_LIN))

    # -- brows --------------------------------------------------------------------------

    def brows(self) -> None:
        t, p, rng = self.t, self.lm.points, self.rng
        tint = np.zeros(self.shape)
        roots, dirs, lengths, bends = [], [], [], []
        for side, sgn in (("right", -1.0), ("left", 1.0)):
            pts = np.array([p[f"{side}_brow_{k}"] for k in ("inner", "mid", "outer")])
            a = sgn * pts[:, 0]  # lateral coordinate, increasing outward
            coef = np.polyfit(a, pts[:, 1], 2)
            slope_coef = np.polyder(coef)
            head, tail = a[0] - 2.0, a[2] + 3.0
            span = tail - head

            def height(s, thick=t.brow_thickness):
                s = np.clip(s, 0.0, 1.0)
                return thick * (0.8 + 0.2 * np.clip(s / 0.12, 0.0, 1.0)) * (1.0 - 0.62 * s**1.5)

            ys = np.polyval(coef, np.linspace(head, tail, 20))
            lo = (min(sgn * head, sgn * tail) - 3.0, ys.min() - t.brow_thickness)
            hi = (max(sgn * head, sgn * tail) + 3.0, ys.max() + t.brow_thickness)
            win, X, Y = self.g.window(lo, hi)
            A = sgn * X
            s = (A - head) / span
            slope = np.polyval(slope_coef, A)
            across = (Y - np.polyval(coef, A)) / np.sqrt(1.0 + slope**2)
            env = step(np.abs(across) - 0.5 * height(s), 0.7)
            env *= step(-s * span, 1.0) * step((s - 1.0) * span, 1.8)
            tint[win] = np.maximum(tint[win], env)

            # hairs grow in small clumps that share a root region and a direction
            n_clumps, per_clump = int(rng.poisson(150 * t.brow_density * t.brow_thickness / 9)), 3
            n = n_clumps * per_clump
            s = np.repeat(rng.random(n_clumps) ** 0.9, per_clump) + rng.normal(0, 0.006, n)
            w = np.repeat(rng.uniform(-1.0, 1.0, n_clumps), per_clump) + rng.normal(0, 0.06, n)
            s, w = np.clip(s, 0.0, 1.0), np.clip(w, -1.0, 1.0)
            jitter = np.repeat(rng.normal(0, 10, n_clumps), per_clump) + rng.normal(0, 3, n)
            ar = head + s * span
            slope = np.polyval(slope_coef, ar)
            tangent = np.column_stack([np.full(n, sgn), slope]) / np.sqrt(1 + slope**2)[:, None]
            normal = np.column_stack([-slope * sgn, np.ones(n)]) / np.sqrt(1 + slope**2)[:, None]
            body = np.clip((s - 0.04) / 0.22, 0.0, 1.0)
            theta = np.deg2rad((1 - body) * 75.0 + body * (8.0 - 28.0 * w) + jitter)
            roots.append(
                np.column_stack([sgn * ar, np.polyval(coef, ar)])
                + (0.45 * w * height(s))[:, None] * normal
            )
            dirs.append(np.cos(theta)[:, None] * tangent + np.sin(theta)[:, None] * normal)
            lengths.append((3.5 + 3.5 * body) * rng.uniform(0.75, 1.25, n))
            bends.append(-0.15 * lengths[-1][:, None] * normal)
        cover = strands(
            self.g,
            np.vstack(roots),
            np.vstack(dirs),
            np.concatenate(lengths),
            0.1,
            np.vstack(bends),
        )
        alpha = 1.0 - (1.0 - 0.3 * t.brow_density * tint) * np.exp(-1.4 * cover)
        self.layers.append((alpha, srgb_to_linear(np.asarray(t.brow_rgb))))

    # -- mouth --------------------------------------------------------------------------

    def lips(self) -> None:
        t, p, rng = self.t, self.lm.points, self.rng
        right, left = p["right_mouth_corner"], p["left_mouth_corner"]
        top, bottom = p["upper_lip"], p["lower_lip"]
        x0, half = 0.5 * (right[0] + left[0]), 0.5 * (left[0] - right[0])
        gradient = (left[1] - right[1]) / (left[0] - right[0])

        def slit(x):
            return right[1] + (x - right[0]) * gradient

        h_up, h_lo = top[1] - slit(top[0]), slit(bottom[0]) - bottom[1]
        win, X, Y = self.g.window(
            (x0 - half - 8.0, bottom[1] - 6.0), (x0 + half + 8.0, top[1] + 6.0)
        )
        s = np.abs(X - x0) / half
        q = np.clip(s, 0.0, 1.0)
        bow = (1.0 + 0.22 * np.exp(-(((q - 0.25) / 0.12) ** 2))) * (
            1.0 - 0.14 * np.exp(-((q / 0.05) ** 2))
        )
        bow0 = (1.0 + 0.22 * np.exp(-((0.25 / 0.12) ** 2))) * 0.86
        up = slit(X) + h_up * (1.0 - q**2) ** 0.75 * bow / bow0
        lo = slit(X) - h_lo * (1.0 - q**2.2) ** 0.6
        dx = self.g.x[1] - self.g.x[0]
        cos_up = 1.0 / np.sqrt(1.0 + (np.gradient(up, axis=1) / dx) ** 2)
        cos_lo = 1.0 / np.sqrt(1.0 + (np.gradient(lo, axis=1) / dx) ** 2)
        d_up, d_lo = (Y - up) * cos_up, (lo - Y) * cos_lo
        alpha = step(d_up, 0.3) * step(d_lo, 0.35) * step((s - 1.0) * half, 0.5)
        self.lip_alpha[win] = alpha

        # the vermilion: more blood, the skin's melanin scaled, redder toward the lip line,
        # with fine vertical lip lines
        ds = Y - slit(X)
        inner = np.exp(-0.5 * (ds / (0.45 * np.where(ds > 0, h_up, h_lo))) ** 2)
        melanin = LIP_MELANIN + self.melanin[win] * t.lip_pigment * (
            1.0 + 0.1 * (ds > 0) * min(t.melanin, 1.0)
        )
        blood = self.haemoglobin[win] + t.lip_redness * (0.85 + 0.3 * inner)
        lines = rng.standard_normal(X.shape)
        lines = ndimage.gaussian_filter(lines, (self.mm(0.9), max(self.mm(0.15), 0.5)))
        lines *= (0.7 + 0.3 * np.abs(noise(rng, X.shape, self.mm(2.0)))) / lines.std()
        blood *= np.exp(0.06 * noise(rng, X.shape, self.mm(1.5)))
        grain = noise(rng, X.shape, self.mm(0.35))
        shade = np.exp(0.1 * lines + 0.05 * grain) * (
            1.0 - 0.08 * np.exp(-0.5 * (np.minimum(d_up, d_lo) / 0.6) ** 2)
        )
        lip = LIP_SCALE * skin_reflectance(melanin, blood, np.float32)
        self.lip_colour[win] = lip * shade[..., None]
        # the white roll: paler skin just above the upper vermilion border
        roll = np.exp(-0.5 * ((d_up - 0.6) / 0.4) ** 2) * (d_up > 0) * (1.0 - q**2)
        self.haemoglobin[win] -= 0.15 * roll * self.haemoglobin[win]
        self.detail[win] *= 1.0 + 0.03 * roll

        # the lip line, darkening toward the corners, and the commissures
        d, _ = polyline_distance(X, Y, self.lm.slit, closed=True)
        line = np.exp(-0.5 * (d / 0.45) ** 2) * (0.3 + 0.35 * q**2)
        dark = line
        for corner, sgn in ((right, -1.0), (left, 1.0)):
            c = corner + (0.4 * sgn, 0.0)
            dark = dark + 0.45 * gauss(X, Y, c, 1.6, 0.75)
            crease = corner + (2.5 * sgn, -2.0)
            dark = dark + 0.12 * gauss(X, Y, crease, 1.2, 1.6)
        self.late[win] *= 1.0 - np.clip(dark, 0.0, 0.8)

    # -- nose ---------------------------------------------------------------------------

    def nose(self) -> None:
        p = self.lm.points
        tip = p["nose_tip"]
        nostrils = np.zeros(self.shape)
        for side, sgn in (("right", -1.0), ("left", 1.0)):
            wing = p[f"{side}_nose_wing"]
            nw = abs(wing[0] - tip[0])
            win, X, Y = self.g.window(
                (min(tip[0], wing[0]) - 0.5 * nw, wing[1] - 0.6 * nw),
                (max(tip[0], wing[0]) + 0.6 * nw, tip[1] + 0.5 * nw),
            )
            # nostril: a tilted ellipse between the tip and the wing, its outer end higher
            c = (tip[0] + 0.36 * (wing[0] - tip[0]), tip[1] + 0.6 * (wing[1] - tip[1]) - 0.26 * nw)
            ang = np.deg2rad(22.0) * sgn
            u = (X - c[0]) * np.cos(ang) + (Y - c[1]) * np.sin(ang)
            v = -(X - c[0]) * np.sin(ang) + (Y - c[1]) * np.cos(ang)
            a, b = 0.18 * nw, 0.1 * nw
            r = np.sqrt((u / a) ** 2 + (v / b) ** 2)
            nostrils[win] = np.maximum(nostrils[win], 0.92 * step((r - 1.0) * b, 0.35))
            # alar crease: an arc around the wing, open toward the nose
            radius = 0.3 * nw
            cc = wing - (sgn * (radius - 0.05 * nw), 0.03 * nw)
            rho = np.hypot(X - cc[0], Y - cc[1])
            phi = np.arctan2(Y - cc[1], sgn * (X - cc[0]))  # 0 lateral, +pi/2 up
            arc = np.clip(
                np.cos(0.5 * np.pi * np.clip(phi / np.deg2rad(np.where(phi > 0, 110, 100)), -1, 1)),
                0,
                1,
            )
            crease = np.exp(-0.5 * ((rho - radius) / 0.55) ** 2) * arc
            self.late[win] *= 1.0 - 0.35 * crease
            self.haemoglobin[win] += 0.15 * gauss(X, Y, cc, radius, radius)
            # nasolabial fold: a faint line from beside the wing toward the mouth corner
            corner = p[f"{side}_mouth_corner"]
            fold = np.array(
                [wing + (0.25 * nw * sgn, -0.2 * nw), corner + (0.3 * nw * sgn, -0.5 * nw)]
            )
            fwin, FX, FY = self.g.window(fold.min(0) - 4.0, fold.max(0) + 4.0)
            d, along = polyline_distance(FX, FY, fold, closed=False)
            self.late[fwin] *= 1.0 - 0.07 * np.exp(-0.5 * (d / 1.3) ** 2) * arch(along, 0.6)
        self.layers.append((nostrils, _NOSTRIL_LIN))

    # -- stubble ------------------------------------------------------------------------

    def stubble(self) -> None:
        t, p, rng = self.t, self.lm.points, self.rng
        if t.stubble <= 0.0:
            return
        corner, wing = p["left_mouth_corner"], p["left_nose_wing"]
        nw, eye_y = abs(wing[0] - p["nose_tip"][0]), p["left_eye_outer"][1]
        # upper edge of the beard, by distance from the midline: under the nose, down to
        # beside the mouth corners, then up the cheeks to the sideburns
        knots = [0.0, 0.8 * nw, corner[0] + 2, corner[0] + 12, corner[0] + 28, corner[0] + 44, 500]
        edge = [wing[1] - 0.45 * nw, wing[1] - 0.4 * nw, corner[1] + 5.0, corner[1] + 9.0]
        edge += [corner[1] + 28.0, eye_y - 8.0, eye_y - 8.0]
        edge_y = np.interp(np.abs(self.X), knots, edge) + 2.5 * noise(rng, self.shape, self.mm(5))
        beard = step(self.Y - edge_y + 4.0, 4.0)
        beard *= 1.0 - np.clip(1.6 * self.lip_alpha, 0.0, 1.0)
        beard *= 1.0 + 0.3 * noise(rng, self.shape, self.mm(6.0)).clip(-1.0, 1.0)
        area = 180.0 * 150.0
        n = int(0.5 * area)
        dots = self.spots(
            n,
            (-90.0, -135.0),
            (90.0, 15.0),
            lambda x, y: np.ones_like(x),
            0.12,
            rng.uniform(0.4, 1.0, n),
        )
        alpha = t.stubble * beard * (0.2 + 0.35 * np.clip(dots, 0.0, 1.0))
        colour = srgb_to_linear(np.asarray(t.brow_rgb)) * (0.75, 0.8, 0.9)
        self.layers.append((alpha, colour))

    # -- result -------------------------------------------------------------------------

    def compose(self) -> np.ndarray:
        col = skin_reflectance(self.melanin, self.haemoglobin, np.float32)
        col *= self.detail[..., None]
        over(col, self.lip_alpha, self.lip_colour)
        col *= self.late[..., None]
        for alpha, colour in self.layers:
            over(col, alpha, colour)
        # no albedo is near white: compress smoothly from 0.8 toward at most 0.95
        knee = col > 0.8
        col[knee] = 0.8 + 0.15 * np.tanh((col[knee] - 0.8) / 0.15)
        lut = srgb_lut()
        return lut[(np.clip(col, 0.0, 1.0) * (len(lut) - 1) + 0.5).astype(np.int32)]


def albedo_texture(
    model: FaceModel, traits: SkinTraits, rng: np.random.Generator, size: int = 512
) -> np.ndarray:
    """Paint a subject's albedo texture in the model's uv space.

    Parameters
    ----------
    model : FaceModel
        Supplies the feature points and the eye and lip openings (its dense mesh).
    traits : SkinTraits
        The subject's appearance (see `sample_traits`).
    rng : numpy.random.Generator
        Source of all the texture's randomness (pores, freckles, hairs, ...).
    size : int
        Width and height in texels (at least 128); 512 gives 0.47 mm per texel.

    Returns
    -------
    ndarray of shape (size, size, 3), uint8
        sRGB albedo; texel ``(r, c)`` is centred at ``u = (c + 0.5) / size``,
        ``v = 1 - (r + 0.5) / size`` (v = 0 at the bottom row).
    """
    if int(size) != size or size < 128:
        raise ValueError(f"albedo_texture: size must be an integer >= 128, got {size}")
    painter = _Painter(model, traits, rng, int(size))
    painter.skin()
    painter.lips()
    painter.nose()
    painter.eyes()
    painter.stubble()
    painter.brows()
    return painter.compose()
