"""Motion labels (kitchen_sim.motion): how each moving fixture moves, from the scene's own
joints, in the camera's optical frame."""

import json

import mujoco
import numpy as np
import pytest

from kitchen_sim import dataset
from kitchen_sim.detections import Detections
from kitchen_sim.envs import KitchenActEnv
from kitchen_sim.envs.base import VIEW_LABELS
from kitchen_sim.labels import render_labelled
from kitchen_sim.motion import MOTION_TYPES, BoxMotions
from kitchen_sim.stats import dataset_stats


@pytest.fixture(scope="module", params=["drawer", "door"])
def episode(request):
    env = KitchenActEnv(family=request.param, image=False, view_size=(160, 120))
    env.reset(seed=101)
    yield env
    env.close()


def _label(env, instance_id):
    labels = render_labelled(env.scene, env.data, env._view, VIEW_LABELS).labels
    return next(lb for lb in labels if lb.instance_id == instance_id)


def test_a_drawer_slides_and_a_door_turns_about_its_hinge_opening_positive(episode):
    target = episode.targets[0]
    motion, joint = target.motion, episode.affordance.joint
    pose = episode._head.pose
    axis = pose.rotation @ np.asarray(motion.axis)  # back to the world
    lo, hi = episode.model.jnt_range[joint]
    opens = 1.0 if hi > 0 else -1.0
    assert np.allclose(axis, opens * episode.data.xaxis[joint], atol=1e-6)
    assert np.isclose(np.linalg.norm(motion.axis), 1.0)
    assert motion.range == pytest.approx(max(abs(lo), abs(hi)))
    assert 0.2 < motion.diagonal < 2.0  # the door or the drawer, not its handle
    if episode.affordance.family == "drawer":
        assert motion.type == "translation" and motion.origin is None
        assert int(episode.model.jnt_type[joint]) == mujoco.mjtJoint.mjJNT_SLIDE
    else:
        assert motion.type == "rotation"
        origin = pose.camera_to_world(np.asarray(motion.origin)[None])[0]
        off = origin - episode.data.xanchor[joint]  # on the hinge's line
        assert np.linalg.norm(off - (off @ axis) * axis) < 1e-6
        assert np.linalg.norm(off) < 1e-6
    # opening along the axis moves the part that way: a right-hand turn or a slide
    q = episode.model.jnt_qposadr[joint]
    handle = episode.model.geom(episode.scene.areas[target.instance_id - 1].geoms[0]).id
    before = episode.data.geom_xpos[handle].copy()
    start = episode.data.qpos[q]
    episode.data.qpos[q] = start + opens * 0.05 * motion.range
    mujoco.mj_forward(episode.model, episode.data)
    moved = episode.data.geom_xpos[handle] - before
    if motion.type == "translation":
        assert moved @ axis == pytest.approx(0.05 * motion.range, rel=1e-6)
    else:  # right-handed about the axis through its origin
        turning = np.cross(axis, before - episode.data.xanchor[joint])
        assert moved @ turning > 0
    episode.data.qpos[q] = start
    mujoco.mj_forward(episode.model, episode.data)


def test_a_shut_and_a_half_open_fixture_differ_only_in_state(episode):
    target = episode.targets[0]
    joint = episode.affordance.joint
    q = episode.model.jnt_qposadr[joint]
    lo, hi = episode.model.jnt_range[joint]
    open_to = hi if abs(hi) >= abs(lo) else lo
    start = float(episode.data.qpos[q])
    episode.data.qpos[q] = 0.0
    mujoco.mj_forward(episode.model, episode.data)
    shut = _label(episode, target.instance_id).motion
    episode.data.qpos[q] = 0.5 * open_to
    mujoco.mj_forward(episode.model, episode.data)
    half = _label(episode, target.instance_id).motion
    episode.data.qpos[q] = start
    mujoco.mj_forward(episode.model, episode.data)
    assert shut.state == 0.0 and half.state == pytest.approx(0.5)
    a, b = shut.to_dict(), half.to_dict()
    assert {k: v for k, v in a.items() if k != "state"} == {
        k: v for k, v in b.items() if k != "state"
    }


def test_coco_holds_motion_for_moving_areas_and_cameras_for_images(tiny_dataset):
    coco = dataset.read_annotations(tiny_dataset)
    moving = [a for a in coco["annotations"] if "motion" in a]
    assert moving, "a kitchen view shows doors, drawers or knobs"
    for a in moving:
        m = a["motion"]
        assert m["type"] in ("rotation", "translation") and 0.0 <= m["state"] <= 1.0
        assert np.isclose(np.linalg.norm(m["axis"]), 1.0, atol=1e-5)
        assert ("origin" in m) == (m["type"] == "rotation") and m["range"] > 0
        assert 0.01 < m["diagonal"] < 3.0
    objects = [a for a in coco["annotations"] if a["category_id"] in range(6, 12)]
    assert objects and not any("motion" in a for a in objects)  # objects and furniture
    for image in coco["images"]:
        camera = image["camera"]
        assert set(camera) == set(dataset.CAMERA_KEYS)
        assert np.allclose(np.asarray(camera["rotation"]) @ np.asarray(camera["rotation"]).T,
                           np.eye(3), atol=1e-6)  # fmt: skip
    counts = dataset_stats(tiny_dataset)["motion"]
    assert counts["rotation"] + counts["translation"] == len(moving)


def test_the_overlay_draws_each_motion_the_way_it_opens(episode):
    from kitchen_sim.visualize import MOTION_COLOURS, draw_boxes, draw_motion

    frame, target = episode._head, episode.targets[0]
    plain = draw_boxes(frame.rgb, [target.bbox], [target.category_id], legend=False)
    motion = Detections.from_labels([target]).motion
    box = np.array([target.bbox])
    drawn = draw_motion(plain.copy(), box, motion, frame.intrinsics, frame.depth)
    drawn = np.asarray(drawn).astype(int)
    changed = np.any(drawn != np.asarray(plain), axis=-1)
    assert changed.sum() > 20
    colour = np.array(MOTION_COLOURS[target.motion.type])
    assert (np.abs(drawn[changed] - colour).sum(axis=1) < 30).any()
    still = draw_motion(plain.copy(), box, BoxMotions.none(1), frame.intrinsics, frame.depth)
    assert not np.any(np.asarray(still) != np.asarray(plain))
    legend = draw_boxes(frame.rgb, [target.bbox], [target.category_id])  # the legend at right
    k = frame.intrinsics
    nan = np.full((1, 3), np.nan)
    across = BoxMotions(np.ones(1, int), np.array([[1.0, 0.0, 0.0]]), nan, nan[:, 0])  # a slide
    right = np.array([[k.width - 12.0, k.height / 2 - 6, k.width - 2.0, k.height / 2 + 6]])
    runs_out = np.asarray(draw_motion(legend.copy(), right, across, k, frame.depth)).astype(int)
    changed = np.any(runs_out != np.asarray(legend), axis=-1)
    assert changed[:, : k.width].sum() > 20 and not changed[:, k.width :].any()


def _rotate(points, axis, origin, angle):
    """Rodrigues: `points` turned by `angle` (right-handed) about the line (axis, origin)."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    v = np.asarray(points, float) - origin
    turned = (
        v * np.cos(angle)
        + np.cross(a, v) * np.sin(angle)
        + np.outer(v @ a, a) * (1 - np.cos(angle))
    )
    return turned + origin


def test_mirrored_motions_move_the_mirrored_part_the_mirrored_way():
    """Mirroring the image (x -> -x in the camera frame) must mirror what each motion does to
    the part: a door's opening turn, a drawer's pull; the round trip through COCO keeps it."""
    rng = np.random.default_rng(0)
    door = {
        "type": "rotation",
        "axis": [0.3, -0.9, 0.3],
        "origin": [0.4, 0.1, 2.0],
        "diagonal": 0.8,
    }
    drawer = {"type": "translation", "axis": [0.2, 0.1, -0.97], "diagonal": 0.9}
    motions = BoxMotions.from_dicts([door, drawer, None])
    mirror = np.array([-1.0, 1.0, 1.0])
    flipped = motions.mirrored()
    part = rng.normal([0, 0, 2], 0.3, size=(5, 3))
    opened = _rotate(part, motions.axes[0], motions.origins[0], 0.4)
    np.testing.assert_allclose(
        _rotate(part * mirror, flipped.axes[0], flipped.origins[0], 0.4), opened * mirror, atol=1e-5
    )
    pulled = part + 0.2 * motions.axes[1]
    np.testing.assert_allclose(part * mirror + 0.2 * flipped.axes[1], pulled * mirror, atol=1e-6)
    assert flipped.types.tolist() == [0, 1, -1] and np.isnan(flipped.origins[1:]).all()
    again = BoxMotions.from_dicts([motions.to_dict(k) for k in range(3)])
    np.testing.assert_allclose(again.axes, motions.axes, atol=1e-6)
    assert motions.to_dict(2) is None and "origin" not in motions.to_dict(1)
    with pytest.raises(ValueError, match="a motion must be"):
        BoxMotions.from_dicts([{"type": "twist", "axis": [0, 0, 1]}])


def test_detections_carry_motion_through_coco_results_and_subsets(views):
    labels = views[7].labels
    assert any(lb.motion is not None for lb in labels) and any(lb.motion is None for lb in labels)
    det = Detections.from_labels(labels)
    assert det.motion is not None and (det.motion.types >= 0).sum() == sum(
        lb.motion is not None for lb in labels
    )
    rows = det.coco_results(3)
    assert sum("motion" in r for r in rows) == sum(lb.motion is not None for lb in labels)
    back = Detections.from_coco(json.loads(json.dumps(rows)))
    np.testing.assert_array_equal(back.motion.types, det.motion.types)
    np.testing.assert_allclose(back.motion.axes, det.motion.axes, atol=1e-6)
    moving = det.motion.types >= 0
    assert (det[moving].motion.types >= 0).all() and det.sorted().motion is not None


def _level_labels(folder):
    """Per image of a dataset with depth: its depth, intrinsics, up, and the boxes, axes,
    motion types and categories of its labels whose part moves about (or along) a level
    axis."""
    from kitchen_sim.camera import Intrinsics

    coco = json.loads((folder / "annotations.json").read_text())
    for image in coco["images"]:
        cam = image["camera"]
        up = np.asarray(cam["rotation"])[2]
        anns = [a for a in coco["annotations"] if a["image_id"] == image["id"] and "motion" in a]
        axes = np.array([a["motion"]["axis"] for a in anns]).reshape(-1, 3)
        level = np.abs(axes @ up) < 0.5
        boxes = np.array([dataset.xywh_to_xyxy(a["bbox"]) for a in anns]).reshape(-1, 4)
        types = np.array([MOTION_TYPES.index(a["motion"]["type"]) for a in anns], np.int64)
        ids = np.array([a["category_id"] for a in anns], np.int64)
        k = Intrinsics(cam["fx"], cam["fy"], cam["cx"], cam["cy"], image["width"], image["height"])
        depth = dataset.read_depth(folder, image["file_name"])
        yield depth, k, up, boxes[level], axes[level], types[level], ids[level]


def test_depth_squares_level_axes_to_the_surfaces_their_parts_lie_on(tiny_dataset):
    """The rendered depth's upright surfaces give each level axis its direction (a drawer
    slides along its front's normal, out of it; a stove knob turns about its panel's):
    axes predicted 10 degrees off in yaw and tilt are made the labels' again, a rotation's
    sign kept; a drawer's slide predicted the wrong way, or as a turn about its front's
    normal, is the slide out of it."""
    from kitchen_sim.camera import upright_surfaces
    from kitchen_sim.ontology import covered

    found = slides = 0
    for depth, k, up, boxes, axes, types, ids in _level_labels(tiny_dataset):
        normals = upright_surfaces(depth, boxes, k, up)[0]
        known = np.isfinite(normals).all(axis=1)
        found += int(known.sum())
        if not known.any():
            continue
        np.testing.assert_allclose(np.linalg.norm(normals[known], axis=1), 1.0, atol=1e-6)
        assert (normals[known, 2] <= 0).all()  # towards the camera
        turn = np.radians(10.0)  # about up, then tilted towards it
        across = np.cross(up, axes)
        off = np.cos(turn) * axes + np.sin(turn) * across
        off = np.cos(turn) * off + np.sin(turn) * up
        n, slide = len(axes), types == MOTION_TYPES.index("translation")
        off[slide] *= -1  # the wrong way
        guess = BoxMotions(types, off, np.full((n, 3), np.nan), np.ones(n))
        straight = guess.upright(up, normals).axes
        np.testing.assert_allclose(straight[known], axes[known], atol=0.02)
        np.testing.assert_allclose(straight[~known] @ up, 0.0, atol=1e-6)  # levelled only
        opens = np.isin(ids, covered("to open"))
        turning = BoxMotions(np.zeros(n), axes, np.zeros((n, 3)), np.ones(n))
        made = turning.upright(up, normals, opens)
        out = known & slide & opens  # a drawer's part, said to turn about its slide
        slides += int(out.sum())
        assert (made.types[out] == MOTION_TYPES.index("translation")).all()
        assert np.isnan(made.origins[out]).all()
        np.testing.assert_allclose(made.axes[out], axes[out], atol=0.02)
    assert found >= 4 and slides >= 1, (found, slides)


def test_axes_are_made_vertical_or_level_whichever_they_lie_nearer():
    up = np.array([0.0, -0.92, -0.38])
    up /= np.linalg.norm(up)
    side = np.cross(up, [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    axes = np.array([-up + 0.3 * side, side + 0.4 * up, np.zeros(3)])
    motions = BoxMotions(np.array([0, 1, -1]), axes, np.full((3, 3), np.nan), np.ones(3))
    straight = motions.upright(up).axes
    np.testing.assert_allclose(straight[0], -up, atol=1e-6)  # a hinge, its sign kept
    np.testing.assert_allclose(straight[1], side, atol=1e-6)  # a slide, level
    np.testing.assert_array_equal(straight[2], 0.0)  # moves nothing: no axis


def test_a_shut_doors_hinge_lies_in_the_plane_the_depth_shows_about_its_handle(shut_doors):
    """The upright surface fitted about a shut door's handle is the door's front: its hinge
    (the label's origin) lies within 3 cm of that plane, where the detector's origin is put
    (about an open door's handle the fit may find what stands behind it instead)."""
    off = []
    for view in shut_doors:
        for a, n, p in zip(view["anns"], view["normals"], view["points"], strict=True):
            if np.isfinite(n).all():
                off.append(abs((np.asarray(a["motion"]["origin"]) - p) @ n))
    assert len(off) >= 3 and max(off) < 0.03, off
