"""What a real camera does to the image after the optics: exposure, white balance, sensor
noise, defocus blur and JPEG compression, applied to a rendered RGB image. The geometry is
untouched, so every label stays right.

A `kitchen_sim.scene.spec.SensorSpec` is one image's drawn settings (in its `SceneSpec`, so
an image regenerates exactly); `kitchen_sim.scene.sampling.sample_sensor` draws one from
the `Randomization` ranges, and `apply` applies it. The default `SensorSpec()` is the
identity.
"""

from __future__ import annotations

import io

import numpy as np

from kitchen_sim.scene.spec import SensorSpec

NOISE_STREAM = 12  # the noise's generator: default_rng([scene seed, NOISE_STREAM])


def apply(rgb: np.ndarray, sensor: SensorSpec, rng: np.random.Generator) -> np.ndarray:
    """`rgb` ([H, W, 3] uint8) as the camera `sensor` would have recorded it."""
    if sensor.identity:
        return rgb
    from PIL import Image, ImageFilter

    image = rgb.astype(np.float32) * (2.0**sensor.exposure_stops)
    image *= np.asarray(sensor.white_balance, np.float32)
    if sensor.noise_std > 0:
        image += rng.normal(0.0, sensor.noise_std, image.shape).astype(np.float32)
    out = Image.fromarray(np.clip(image, 0, 255).round().astype(np.uint8))
    if sensor.blur_sigma > 0:
        out = out.filter(ImageFilter.GaussianBlur(sensor.blur_sigma))
    if sensor.jpeg_quality < 100:
        buf = io.BytesIO()
        out.save(buf, format="JPEG", quality=sensor.jpeg_quality)
        out = Image.open(io.BytesIO(buf.getvalue())).convert("RGB")
    return np.asarray(out)
