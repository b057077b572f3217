"""Mirror completion of an object cloud (tasks.complete_mirror)."""

import cv2
import numpy as np

from artifacts.geometry import look_at
from tasks.complete_mirror import mirror_completion
from tasks.lift_clouds import lift_masked
from tests.tasks.synth import K_BENCH as K
from tests.tasks.synth import render_solids as render

CAM = look_at([0.1, 0.55, 0.45], [0.0, 0.0, 0.03])  # from +y and above: the far side is -y
# A wide body under a narrower top; the body's far strip (y < -0.026) is missing from the rendering, as the
# top would hide it from this camera anyway.
BODY, TOP = (-0.06, 0.06, -0.026, 0.03, 0.0, 0.024), (-0.06, 0.06, -0.026, 0.026, 0.024, 0.04)


def _cloud(depth, mask):
    """The lifted cloud voxelised at 5 mm, as lift_clouds gives it (even density per area)."""
    import open3d as o3d

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(lift_masked(depth, K, CAM, mask)))
    return np.asarray(pcd.voxel_down_sample(0.005).points)


def _centre(P):
    (cx, cy), _, _ = cv2.minAreaRect(P[:, :2].astype(np.float32))
    return np.array([cx, cy])


def test_the_far_side_the_near_part_hides_is_the_mirror_image_of_the_near_side():
    """Seen from +y, the cloud lacks the body's far strip (the top hides it). The top, seen whole, fixes the
    plane y = 0, and the mirror image of the near strip restores the far one: the rectangle's centre moves
    back onto the axis."""
    depth, mask = render(CAM, boxes=[BODY, TOP])
    P = _cloud(depth, mask)
    assert _centre(P)[1] > 0.0015  # the near body strip alone: 2 mm towards the camera
    unknown = np.zeros_like(depth)  # the object view's depth says nothing about the far side
    A = mirror_completion(P, K, CAM, unknown, None)
    assert len(A) and abs(_centre(np.concatenate([P, A]))[1]) < 0.0015  # the plane found within about 1 mm
    assert -0.0335 < A[:, 1].min() < -0.028  # the strip, not beyond it


def test_a_mirror_image_where_the_object_view_saw_past_it_is_refused():
    """A body whose far strip is really missing, seen from above -y as well: the camera saw the floor where
    the mirrored strip would stand, so the object is not symmetric about that plane and nothing is added
    across it."""
    cam = look_at([0.1, -0.55, 0.45], [0.0, 0.0, 0.03])
    depth, mask = render(cam, boxes=[BODY, TOP])
    P = _cloud(*render(CAM, boxes=[BODY, TOP]))
    A = mirror_completion(P, K, cam, depth, mask)
    assert not len(A) or A[:, 1].min() > -0.027  # nothing past the body's real far face


def test_place_object_adds_the_mirror_completion_of_what_is_not_round_and_keeps_it_a_prism(monkeypatch):
    """``complete: revolve+mirror``: a cloud that is not round gets its mirror completion; its outline is still
    dropped onto the base and inflated, and the drawn object is still searched over turns."""
    import dataclasses

    import tasks.place_object as po
    from tasks.config_grounding import PlaceObjectConfig
    from tests.tasks.test_complete_shape import _round_object_task

    task, clouds, fp, masks = _round_object_task()
    masks = dataclasses.replace(masks, goal_mask=np.pad(np.ones((40, 40), bool), ((200, 240), (300, 300))))
    extra = clouds.P_obj[:25] + [0.0, 0.0, 0.001]
    monkeypatch.setattr(po, "revolution_rings", lambda *a, **k: (np.zeros((0, 3)), None))  # not round
    monkeypatch.setattr(po, "mirror_completion", lambda *a, **k: extra)
    drops, yaws = [], []
    real_outline, real_fit = po.hull_outline, po.fit_silhouette
    monkeypatch.setattr(po, "hull_outline", lambda P, n, inflate_m=0.0, drop=True: drops.append((drop, inflate_m))
                        or real_outline(P, n, inflate_m, drop=drop))
    monkeypatch.setattr(po, "fit_silhouette", lambda *a, **k: yaws.append(k["yaws_deg"]) or real_fit(*a, **k))
    cfg = PlaceObjectConfig(refine="silhouette", silhouette_yaws_deg=(-10.0, 0.0, 10.0),
                            self_check="record")  # about the completion; the mask is arbitrary
    for complete, added in (("revolve+mirror", 25), ("revolve", 0)):
        drops.clear()
        yaws.clear()
        out = po.place_object(fp, clouds, task, masks, cfg.model_copy(update={"complete": complete}))
        assert out.n_completed == added and len(out.P_obj_grip) == len(clouds.P_obj) + added, complete
        assert set(drops) == {(True, 0.5 * clouds.voxel_m)} and yaws == [(-10.0, 0.0, 10.0)], complete


def test_a_flat_cloud_gets_no_mirror_completion():
    xy = np.random.default_rng(0).uniform(-0.05, 0.05, (200, 2))
    assert len(mirror_completion(np.c_[xy, np.zeros(200)], K, CAM, np.zeros((480, 640), np.float32))) == 0
