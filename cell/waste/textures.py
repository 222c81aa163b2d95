"""Procedural texture images: label bands, printed faces, wood grain, speckle, dirt.

Images are (H, W, 3) uint8 arrays, row 0 at the top (texture v = 1). Painters take an `rng`
(numpy Generator) and draw from it in a fixed order, so a seed gives the same image every time.
"""

from __future__ import annotations

import numpy as np

RGB = tuple[int, int, int]


def solid(shape_hw: tuple[int, int], rgb: RGB) -> np.ndarray:
    """A float image (H, W, 3) in 0..255 filled with `rgb` (painters work in float, `finish` converts)."""
    return np.broadcast_to(np.asarray(rgb, dtype=float), (*shape_hw, 3)).copy()


def finish(img: np.ndarray) -> np.ndarray:
    """Clip a float image to 0..255 and convert it to uint8."""
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def random_print_colour(rng: np.random.Generator, avoid: RGB | None = None) -> RGB:
    """A saturated print colour, far enough from `avoid` to be visible on it."""
    for _ in range(8):
        c = tuple(int(x) for x in rng.integers(0, 256, size=3))
        if avoid is None or np.abs(np.subtract(c, avoid)).sum() > 180:
            return c
    return tuple(255 - int(x) for x in (avoid or (0, 0, 0)))


def add_noise(img: np.ndarray, rng: np.random.Generator, amplitude: float) -> None:
    """Add per-texel brightness noise (in place) of +/- `amplitude` grey levels."""
    img += rng.uniform(-amplitude, amplitude, size=img.shape[:2])[..., None]


def paint_disc(img: np.ndarray, centre_rc: tuple[float, float], radius_px: float, rgb: RGB) -> None:
    """Fill a disc of texels (in place)."""
    rr, cc = np.ogrid[: img.shape[0], : img.shape[1]]
    mask = (rr - centre_rc[0]) ** 2 + (cc - centre_rc[1]) ** 2 <= radius_px**2
    img[mask] = rgb


def paint_print(img: np.ndarray, rows: slice, cols: slice, rng: np.random.Generator, background: RGB) -> None:
    """A printed panel: a background, a logo disc or stripe, and lines of "text" blocks (in place)."""
    panel = img[rows, cols]
    h, w = panel.shape[:2]
    if h < 4 or w < 4:
        return
    panel[:] = background
    ink = random_print_colour(rng, background)
    accent = random_print_colour(rng, background)
    if rng.random() < 0.5:  # logo disc
        paint_disc(panel, (rng.uniform(0.25, 0.5) * h, rng.uniform(0.25, 0.75) * w),
                   rng.uniform(0.12, 0.3) * min(h, w), accent)
    else:  # accent stripe
        r0 = int(rng.uniform(0.1, 0.5) * h)
        panel[r0 : r0 + max(1, int(rng.uniform(0.08, 0.2) * h))] = accent
    n_lines = int(rng.integers(2, 5))
    for k in range(n_lines):
        r0 = int((0.55 + 0.4 * k / n_lines) * h)
        line_h = max(1, h // 25)
        c = int(0.08 * w)
        while c < 0.92 * w:
            word = int(rng.integers(max(2, w // 30), max(3, w // 8)))
            panel[r0 : r0 + line_h, c : min(c + word, int(0.92 * w))] = ink
            c += word + max(1, w // 40)


def paint_label_band(img: np.ndarray, v_lo: float, v_hi: float, rng: np.random.Generator) -> RGB:
    """A printed label around a revolved object between texture v_lo and v_hi (in place).

    Returns the label background colour. The label repeats twice around the circumference (front/back).
    """
    h, w = img.shape[:2]
    r0, r1 = int(round((1 - v_hi) * h)), int(round((1 - v_lo) * h))
    background = random_print_colour(rng)
    half = w // 2
    paint_print(img, slice(r0, r1), slice(0, half), rng, background)
    img[r0:r1, half : 2 * half] = img[r0:r1, 0:half]
    img[r0:r1, 2 * half :] = background
    return background


def paint_wood_grain(img: np.ndarray, rng: np.random.Generator) -> None:
    """Darker wavy grain lines running along the image width (in place)."""
    h, w = img.shape[:2]
    rr, cc = np.mgrid[:h, :w].astype(float)
    freq = rng.uniform(0.25, 0.6)
    wobble = rng.uniform(1.0, 4.0) * np.sin(cc / w * 2 * np.pi * rng.uniform(1.0, 3.0) + rng.uniform(0, 6.3))
    grain = 0.5 + 0.5 * np.sin((rr + wobble) * freq)
    img *= (1.0 - 0.25 * grain**3)[..., None]


def paint_speckle(img: np.ndarray, rng: np.random.Generator, fraction: float, amount: float) -> None:
    """Darken a random `fraction` of texels by `amount` (0..1) (bead structure of foam) (in place)."""
    mask = rng.random(img.shape[:2]) < fraction
    img[mask] *= 1.0 - amount


def add_soiling(img: np.ndarray, rng: np.random.Generator, *, n_blotches: int | None = None) -> None:
    """Darker brown Gaussian blotches (dirt, food residue) blended into the image (in place)."""
    h, w = img.shape[:2]
    n = int(rng.integers(2, 7)) if n_blotches is None else n_blotches
    dirt = np.array([rng.uniform(60, 110), rng.uniform(45, 80), rng.uniform(20, 50)])
    rr, cc = np.ogrid[:h, :w]
    alpha = np.zeros((h, w))
    for _ in range(n):
        r, c = rng.uniform(0, h), rng.uniform(0, w)
        s = rng.uniform(0.04, 0.15) * max(h, w)
        strength = rng.uniform(0.3, 0.7)
        dc = np.minimum(np.abs(cc - c), w - np.abs(cc - c))  # wraps around u (seamless on revolved meshes)
        alpha = np.maximum(alpha, strength * np.exp(-((rr - r) ** 2 + dc**2) / (2 * s * s)))
    img[:] = img * (1 - alpha[..., None]) + dirt * alpha[..., None]
