"""Make the texture library for appearance randomisation: `assets/textures/*.png` and the
index `assets/textures.json` (name, family, file, mean colour).

    python assets/make_textures.py [--size 256] [--variants 3] [--seed 0]

Every texture is drawn here from seeded noise (nothing is copied), tiles seamlessly (the
noise is synthesised in the Fourier domain, so it is periodic), and comes in `--variants`
colourings per family: wood grains, stone and granite, marble, tiles, brushed and painted
metal, laminates, fabrics, plain and noisy colours. The same seed makes the same files.
"""

from __future__ import annotations

import argparse
import io
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
from PIL import Image

HERE = Path(__file__).resolve().parent
Texture = Callable[[np.random.Generator, int], np.ndarray]  # rng, size -> [S, S, 3] in [0, 1]


def noise(rng: np.random.Generator, size: int, beta: float = 2.0, stretch=(1.0, 1.0)):
    """Periodic fractal noise in [0, 1]: white noise shaped to a 1/f^beta power spectrum;
    `stretch` (x, y) > 1 makes features longer along that axis."""
    fy = np.fft.fftfreq(size)[:, None] * stretch[1]
    fx = np.fft.fftfreq(size)[None, :] * stretch[0]
    f = np.hypot(fx, fy)
    f[0, 0] = 1.0
    spectrum = np.fft.fft2(rng.standard_normal((size, size))) / f ** (beta / 2)
    spectrum[0, 0] = 0.0
    field = np.fft.ifft2(spectrum).real
    return (field - field.min()) / (np.ptp(field) + 1e-9)


def mix(a, b, t):
    """Colours `a` to `b` (RGB in [0, 1]) along the field `t` in [0, 1]."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a + (b - a) * np.clip(t, 0, 1)[..., None]


def _rgb(hex_: str) -> np.ndarray:
    v = int(hex_, 16)
    return np.array([v >> 16 & 255, v >> 8 & 255, v & 255]) / 255


def _coords(size: int) -> tuple[np.ndarray, np.ndarray]:
    y, x = np.mgrid[0:size, 0:size] / size
    return x, y


def wood(light: str, dark: str) -> Texture:
    def make(rng, size):
        x, _ = _coords(size)
        warp = noise(rng, size, 2.5, stretch=(1.0, 8.0))
        rings = 0.5 + 0.5 * np.sin(2 * np.pi * (7 * x + 3.0 * warp))
        grain = noise(rng, size, 1.2, stretch=(1.0, 12.0))
        return mix(_rgb(light), _rgb(dark), 0.65 * rings**3 + 0.35 * grain)

    return make


def granite(base: str, *specks: str) -> Texture:
    def make(rng, size):
        out = mix(_rgb(base) * 0.85, _rgb(base), noise(rng, size, 2.0))
        for colour in specks:
            fine = noise(rng, size, 0.6)
            out[fine > 0.72] = _rgb(colour)
        return out

    return make


def marble(base: str, vein: str) -> Texture:
    def make(rng, size):
        x, y = _coords(size)
        turbulence = noise(rng, size, 2.2)
        veins = np.abs(np.sin(2 * np.pi * (2 * x + y + 2.5 * turbulence))) ** 0.25
        cloud = noise(rng, size, 2.0)
        return mix(_rgb(vein), _rgb(base), 0.75 * veins + 0.25 * cloud)

    return make


def tiles(colour: str, grout: str, per_side: int, offset: bool) -> Texture:
    def make(rng, size):
        x, y = _coords(size)
        rows = np.floor(y * per_side)
        shift = (rows % 2) * 0.5 if offset else 0.0
        u, v = (x * per_side / (2 if offset else 1) + shift) % 1, (y * per_side) % 1
        line = 0.04
        is_grout = (u < line) | (v < line * (2 if offset else 1))
        tile_id = (np.floor(x * per_side / (2 if offset else 1) + shift) + 31 * rows).astype(int)
        jitter = rng.uniform(0.92, 1.04, tile_id.max() + 1)[tile_id]
        out = mix(_rgb(colour) * 0.95, _rgb(colour), noise(rng, size, 1.5)) * jitter[..., None]
        out[is_grout] = _rgb(grout)
        return out

    return make


def brushed(colour: str) -> Texture:
    def make(rng, size):
        streaks = noise(rng, size, 1.0, stretch=(1.0, 40.0))
        return mix(_rgb(colour) * 0.78, _rgb(colour), streaks)

    return make


def painted(colour: str) -> Texture:
    def make(rng, size):
        peel = noise(rng, size, 1.6)
        return mix(_rgb(colour) * 0.93, _rgb(colour), peel)

    return make


def laminate(colour: str, fleck: str) -> Texture:
    def make(rng, size):
        out = mix(_rgb(colour) * 0.96, _rgb(colour), noise(rng, size, 1.8))
        out[noise(rng, size, 0.3) > 0.8] = _rgb(fleck)
        return out

    return make


def fabric(warp: str, weft: str) -> Texture:
    def make(rng, size):
        x, y = _coords(size)
        threads = size // 4
        over = (np.floor(x * threads) + np.floor(y * threads)) % 2
        fibre = noise(rng, size, 0.8)
        shade = 0.5 + 0.5 * np.sin(np.pi * (x * threads % 1))
        return mix(_rgb(warp), _rgb(weft), 0.6 * over + 0.2 * fibre + 0.2 * shade)

    return make


def plain(colour: str, grain: float) -> Texture:
    def make(rng, size):
        out = np.broadcast_to(_rgb(colour), (size, size, 3)).copy()
        return out + grain * rng.standard_normal((size, size, 1))

    return make


FAMILIES: dict[str, list[Texture]] = {
    "wood": [
        wood("c8a070", "7a4a22"),
        wood("e2c59a", "a97b4b"),
        wood("6e4630", "3a2216"),
        wood("b5835a", "5e3a1e"),
    ],
    "granite": [
        granite("8a8784", "2a2a2a", "d8d4cf"),
        granite("3b3735", "9b928a", "151515"),
        granite("b9a48c", "5a4a3c", "efe6da"),
    ],
    "marble": [marble("f1efea", "8c8c90"), marble("2d2b2b", "d9d4cc"), marble("e8dccb", "a08870")],
    "tiles": [
        tiles("f4f4f0", "b9b5ad", 4, offset=False),
        tiles("6f8fa6", "e8e6e0", 8, offset=True),
        tiles("d9c4a0", "8c8478", 6, offset=False),
    ],
    "brushed_metal": [brushed("d0d2d4"), brushed("a7a9ab"), brushed("c9b48f")],
    "painted_metal": [painted("e9e9e6"), painted("1f1f21"), painted("7a1d1a")],
    "laminate": [
        laminate("e6e1d6", "b0a898"),
        laminate("5b6167", "8d949a"),
        laminate("c7b99a", "8f7e5d"),
    ],
    "fabric": [fabric("8a9bb0", "5c6b80"), fabric("c0a27a", "8d7150"), fabric("6d7b5c", "4a573b")],
    "plain": [plain("f0ede6", 0.0), plain("9aa6ad", 0.0), plain("c7a27c", 0.0)],
    "noisy": [plain("d8d2c4", 0.06), plain("7f868c", 0.09), plain("a45a3c", 0.07)],
}


def png(rgb: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray((np.clip(rgb, 0, 1) * 255).round().astype(np.uint8)).save(
        buf, format="PNG", optimize=True
    )
    return buf.getvalue()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--variants", type=int, default=3, help="colourings per family, at most")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=HERE)
    args = parser.parse_args()
    folder = args.out / "textures"
    folder.mkdir(parents=True, exist_ok=True)
    index = []
    for f, (family, makers) in enumerate(FAMILIES.items()):
        for k, make in enumerate(makers[: args.variants]):
            rgb = make(np.random.default_rng([args.seed, f, k]), args.size)
            name = f"{family}-{k}"
            (folder / f"{name}.png").write_bytes(png(rgb))
            mean = np.clip(rgb, 0, 1).reshape(-1, 3).mean(axis=0)
            index.append(
                {
                    "name": name,
                    "family": family,
                    "file": f"textures/{name}.png",
                    "mean_rgb": [round(float(c), 4) for c in mean],
                }
            )
    (args.out / "textures.json").write_text(json.dumps(index, indent=1) + "\n")
    total = sum(p.stat().st_size for p in folder.glob("*.png"))
    print(f"wrote {len(index)} textures, {total / 2**20:.2f} MB, to {folder}")


if __name__ == "__main__":
    main()
