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


@pytest.fixture(scope="session")
def shut_doors(tiny_dataset):
    """Each tiny-dataset image that shows the handle of a shut door or flap, as a dict: its
    labels (`anns`, COCO annotations), intrinsics `k`, the world's `up` in the camera
    frame, the labels' `boxes` (xyxy), the image's `depth`, and the upright surfaces
    fitted about the boxes (`normals`, `points`: `kitchen_sim.camera.upright_surfaces`)."""
    import numpy as np

    from kitchen_sim import dataset
    from kitchen_sim.camera import Intrinsics, upright_surfaces
    from kitchen_sim.ontology import covered

    coco = dataset.read_annotations(tiny_dataset)
    out = []
    for image in coco["images"]:
        cam = image["camera"]
        anns = [
            a for a in coco["annotations"]
            if a["image_id"] == image["id"] and a.get("motion", {}).get("type") == "rotation"
            and a["category_id"] in covered("to open") and a["motion"]["state"] < 0.05
        ]  # fmt: skip
        if not anns:
            continue
        k = Intrinsics(cam["fx"], cam["fy"], cam["cx"], cam["cy"], image["width"], image["height"])
        up = np.asarray(cam["rotation"])[2]
        boxes = np.array([dataset.xywh_to_xyxy(a["bbox"]) for a in anns])
        depth = dataset.read_depth(tiny_dataset, image["file_name"])
        normals, points = upright_surfaces(depth, boxes, k, up)
        out.append(
            dict(anns=anns, k=k, up=up, boxes=boxes, depth=depth, normals=normals, points=points)
        )
    return out
