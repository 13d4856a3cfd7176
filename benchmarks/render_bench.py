"""Rendering benchmark: labelled kitchen frames per second beside a trivial one-box scene.

A labelled frame is: sample + build + compile the scene, create its renderer, render RGB
and the segment pass (segmentation and metric depth), and label it (area-only and
isolation renders included). The trivial scene's RGB rate, measured in the same run at the
same size and render settings, is the baseline: the target is a ratio >= 0.5 at 320x240.

    python benchmarks/render_bench.py [--scenes 8] [--out benchmarks/results/render.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import statistics
import time
from pathlib import Path

import mujoco
import numpy as np

import kitchen_sim  # noqa: F401  (sets MUJOCO_GL)
from kitchen_sim.labels import label_frame
from kitchen_sim.render import Renderer, RenderSettings
from kitchen_sim.scene.build import build
from kitchen_sim.scene.kitchen import sample_kitchen

SIZES = ((320, 240), (640, 480))


def trivial_model() -> mujoco.MjModel:
    spec = mujoco.MjSpec()
    spec.worldbody.add_light(pos=[0, 0, 3], dir=[0, 0, -1], castshadow=True)
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1])
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.2, 0.2, 0.2], pos=[0, 0, 0.2])
    spec.worldbody.add_camera(name="cam", pos=[0, -2, 1.2], xyaxes=[1, 0, 0, 0, 0.5, 1])
    return spec.compile()


def trivial_rate(width: int, height: int, settings: RenderSettings, frames: int) -> float:
    model = trivial_model()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with Renderer(model, width, height, settings) as r:
        r.rgb(data, "cam")  # warm-up
        start = time.perf_counter()
        for _ in range(frames):
            r.rgb(data, "cam")
        return frames / (time.perf_counter() - start)


def kitchen_timings(width: int, height: int, settings: RenderSettings, seeds: range) -> dict:
    parts: dict[str, list[float]] = {
        k: [] for k in ("build", "renderer", "frame_rgb_segmentation_depth", "labels")
    }
    areas = []
    for seed in seeds:
        t = [time.perf_counter()]
        scene = build(sample_kitchen(seed))
        data = scene.make_data()
        t.append(time.perf_counter())
        with Renderer(scene.model, width, height, settings) as r:
            t.append(time.perf_counter())
            frame = r.frame(data, scene.camera)  # the model's first draws: RGB, segment pass
            t.append(time.perf_counter())
            labels = label_frame(scene, data, frame, r, scene.camera)
            t.append(time.perf_counter())
        for key, dt in zip(parts, np.diff(t), strict=True):
            parts[key].append(float(dt))
        areas.append(len(labels))
    total = sum(sum(v) for v in parts.values())
    return {
        "labelled_frames_per_s": len(seeds) / total,
        "mean_seconds": {k: statistics.fmean(v) for k, v in parts.items()},
        "mean_labelled_areas": statistics.fmean(areas),
    }


def build_timings(seeds: range) -> dict:
    sample, build_compile = [], []
    build(sample_kitchen(seeds[0]))  # Baxter's meshes converted and cached
    for seed in seeds:
        t0 = time.perf_counter()
        spec = sample_kitchen(seed)
        t1 = time.perf_counter()
        build(spec)
        t2 = time.perf_counter()
        sample.append(t1 - t0)
        build_compile.append(t2 - t1)
    return {
        "sample_mean_s": statistics.fmean(sample),
        "build_compile_mean_s": statistics.fmean(build_compile),
        "build_compile_max_s": max(build_compile),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenes", type=int, default=8)
    parser.add_argument("--frames", type=int, default=30, help="trivial-scene frames per size")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/render.json"))
    args = parser.parse_args()
    seeds = range(args.scenes)
    results: dict = {
        "machine": {"platform": platform.platform(), "processor": platform.machine()},
        "mujoco": mujoco.__version__,
        "build": build_timings(seeds),
        "sizes": {},
    }
    for name, settings in (("default", RenderSettings()), ("no_shadows", RenderSettings(0, 0))):
        for width, height in SIZES:
            kitchen = kitchen_timings(width, height, settings, seeds)
            trivial = trivial_rate(width, height, settings, args.frames)
            key = f"{name}@{width}x{height}"
            results["sizes"][key] = {
                "settings": dataclasses.asdict(settings),
                "kitchen": kitchen,
                "trivial_rgb_frames_per_s": trivial,
                "ratio_kitchen_to_trivial": kitchen["labelled_frames_per_s"] / trivial,
            }
            print(
                f"{key}: kitchen {kitchen['labelled_frames_per_s']:.2f} labelled frames/s, "
                f"trivial {trivial:.1f} frames/s, ratio "
                f"{results['sizes'][key]['ratio_kitchen_to_trivial']:.3f}"
            )
    print(
        f"build+compile {results['build']['build_compile_mean_s'] * 1000:.0f} ms mean, "
        f"{results['build']['build_compile_max_s'] * 1000:.0f} ms max"
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2, default=float))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
