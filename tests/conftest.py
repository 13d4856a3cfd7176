"""Shared fixtures: real scenes, real renders (CPU, EGL), cached per session."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import functools

import pytest

from kitchen_sim.labels import LabelledFrame, LabelParams, render_labelled
from kitchen_sim.render import FAST_RENDER, Renderer
from kitchen_sim.scene.build import build
from kitchen_sim.scene.builder import Scene
from kitchen_sim.scene.kitchen import sample_kitchen

FAST = FAST_RENDER


@functools.cache
def kitchen(seed: int) -> Scene:
    return build(sample_kitchen(seed))


@functools.cache
def labelled_view(seed: int, width: int = 640, height: int = 480) -> LabelledFrame:
    scene = kitchen(seed)
    data = scene.make_data()
    with Renderer(scene.model, width, height, FAST) as renderer:
        return render_labelled(scene, data, renderer, LabelParams())


@pytest.fixture(scope="session")
def views() -> dict[int, LabelledFrame]:
    """Labelled 640x480 head-camera views of kitchens 0..19."""
    return {seed: labelled_view(seed) for seed in range(20)}


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    """A real, tiny kitchen-train dataset: 16 images at 200x150, no shadows."""
    from kitchen_sim.generate import GenerateConfig, generate

    out = tmp_path_factory.mktemp("tiny") / "kitchen-train"
    config = GenerateConfig(
        "kitchen-train",
        num_images=8,
        seed=5,
        width=160,
        height=120,
        render=FAST_RENDER,
    )
    generate(out, config, progress=False)
    return out
