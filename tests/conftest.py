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
    """A real, tiny kitchen-train dataset: 8 images at 160x120, no shadows, with depth."""
    from kitchen_sim.generate import GenerateConfig, add_depth, generate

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
    add_depth(out, progress=False)
    return out


def _as_foreign_coco(folder, out):
    """`folder`'s images and boxes as a COCO dataset of other names and ids (PNG photos in
    `pics/`, no manifest): "bar handle" = wrap grasp, switch = electricity, sofa = sit."""
    import json

    from PIL import Image

    coco = json.loads((folder / "annotations.json").read_text())
    ids = {2: (3, "bar handle"), 5: (7, "switch"), 11: (9, "sofa")}
    (out / "pics").mkdir(parents=True)
    images = []
    for im in coco["images"]:
        name = f"pics/{im['id']}.png"
        Image.open(folder / im["file_name"]).save(out / name)
        images.append({"id": im["id"], "file_name": name, "width": 160, "height": 120})
    anns = [{**a, "category_id": ids[a["category_id"]][0]} for a in coco["annotations"]
            if a["category_id"] in ids]  # fmt: skip
    cats = [{"id": i, "name": n} for i, n in ids.values()]
    doc = {"images": images, "annotations": anns, "categories": cats}
    (out / "annotations.json").write_text(json.dumps(doc))
    return out


@pytest.fixture(scope="session")
def as_foreign():
    """`as_foreign(dataset_folder, out)`: the dataset rewritten as a foreign COCO dataset."""
    return _as_foreign_coco
