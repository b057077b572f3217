"""Stage ``execute`` on a generated benchmark task with a hand-made object flow."""

from __future__ import annotations

import dataclasses
import typing

import numpy as np
import pytest

from artifacts.flow import ObjectFlow
from artifacts.geometry import inv_T, make_T
from tasks.bench.scoring import load_ground_truth
from tasks.execute import ExecuteConfig, execute
from tasks.load_task import load_task
from tasks.sim.flight import FlightConfig
from tasks.sim.verdict import judge_placement


def _flow(**kw) -> ObjectFlow:
    hints = typing.get_type_hints(ObjectFlow)
    for f in dataclasses.fields(ObjectFlow):  # fields the flow stage adds get neutral values
        if f.name not in kw and f.default is dataclasses.MISSING:
            kw[f.name] = np.zeros((0, 3)) if hints[f.name] is np.ndarray else hints[f.name]()
    return ObjectFlow(**kw)


def hand_flow(gt, up=0.12, speed=0.4, n=40, frame_offset=(0.0, 0.0, 0.0)) -> ObjectFlow:
    """Up to a safe height, over the goal, straight down: EE poses that put the true object on the goal.

    ``frame_offset`` (object frame, metres) moves the flow's object frame off the true one, as the pipeline's
    is (its origin is the centroid of the observed cloud): the motion, and so the placement, is the same."""
    from tests_support import hand_ee_path

    ts, Ts = hand_ee_path(gt, up, speed, n)
    Te0 = gt.T_world_ee_start
    To0 = Te0 @ inv_T(gt.T_world_ee_grasp) @ gt.T_world_obj_view
    Tobj = Ts @ inv_T(Te0) @ To0 @ make_T(t=frame_offset)
    return _flow(P=Tobj[:, None, :3, 3].copy(), Ts_world_obj=Tobj, Ts_world_ee=Ts, t=ts, min_clearance_m=0.1,
                 smoothness_cost=0.0, n_iterations=0, solver="hand", converged=True, flow_valid=True)


@pytest.fixture(scope="module")
def relative_task(small_bench):
    out, index = small_bench
    tk = next(t for t in index["tasks"] if t["class"] == "relative")
    return out / tk["id"]


def test_execute_places_with_hand_flow(relative_task, tmp_path):
    from artifacts.mcap_log import summarize_mcap
    from artifacts.store import load_artifact, save_artifact

    gt = load_ground_truth(relative_task)
    task = load_task(relative_task)
    cfg = ExecuteConfig(flight=FlightConfig(video_size=(160, 120), video_fps=5.0))
    rep = execute(hand_flow(gt, frame_offset=(0.03, -0.02, 0.05)), task, relative_task, cfg=cfg)
    print(f"execute: {rep.reason}, EE rms {1e3 * rep.ee_error_rms_m:.1f} mm, "
          f"release error {100 * rep.release_error_m:.1f} cm")
    assert rep.target == "sim" and np.isfinite(rep.t_release)
    assert rep.ee_error_rms_m < 0.03
    ok, reason = judge_placement(rep, gt)  # the scorer's call, against the ground truth
    assert (ok, reason) == (rep.success, rep.reason) == (True, "ok"), (reason, rep.contact_pairs)
    # The stage judges against its own plan: the same motion applied to the true start pose, not the flow's
    # object frame (which is offset by 6 cm here).
    assert rep.release_error_m < 0.02
    K = len(rep.t)
    assert rep.base_pose.shape == (K, 7) and rep.joints.shape == (K, 3) and rep.obj_pose.shape == (K, 7)
    files = rep.files()
    summary = summarize_mcap(files["flight.mcap"])
    assert summary["messages"]["/vehicle/pose"] == summary["messages"]["/tracking"] == K
    assert summary["outcome"] == "ok" and not summary["truncated"] and summary["safety_events"] == 0
    # The record carries what the flight was planned on (scene image, the flow) and what it flew.
    assert summary["messages"]["/camera/scene"] == summary["messages"]["/flow"] == 1
    assert summary["metadata"]["task_id"] == task.task_id and "refine_flow" in summary["metadata"]["input_hashes"]
    assert summary["tracking_max_m"] >= rep.ee_error_max_m - 1e-9  # /tracking has every sample, not only tracking
    assert files["flight.mp4"][4:8] == b"ftyp" and rep.keyframes.shape[0] == 3
    ref = save_artifact(rep, tmp_path / "execute", "execute")  # round trip through the store
    back = load_artifact(tmp_path / "execute")
    assert back.reason == "ok" and np.array_equal(back.mcap, rep.mcap) and ref.hash


def test_execute_rejects_bad_flow(relative_task):
    gt = load_ground_truth(relative_task)
    fl = hand_flow(gt)
    bad = dataclasses.replace(fl, t=fl.t[::-1].copy())
    with pytest.raises(ValueError, match="strictly increasing"):
        execute(bad, load_task(relative_task), relative_task)


def test_keyframes_mode_flies_the_same_flight_and_renders_three_frames(relative_task):
    """``video: keyframes`` (a sweep's default) renders the start, release and end frames and no MP4; the
    flight, its verdict and its record do not depend on the rendering."""
    gt = load_ground_truth(relative_task)
    task = load_task(relative_task)
    flow = hand_flow(gt)
    reps = {v: execute(flow, task, relative_task,
                       cfg=ExecuteConfig(flight=FlightConfig(video=v, video_size=(160, 120), video_fps=5.0)))
            for v in ("full", "keyframes", "none")}
    full, key, none = reps["full"], reps["keyframes"], reps["none"]
    assert key.reason == full.reason == none.reason == "ok"
    assert np.array_equal(key.base_pose, full.base_pose) and np.array_equal(none.obj_pose, full.obj_pose)
    assert "flight.mp4" in full.files() and "flight.mp4" not in key.files() and "flight.mp4" not in none.files()
    assert key.keyframes.shape == full.keyframes.shape == (3, 120, 160, 3) and none.keyframes.shape[0] == 0
    assert np.array_equal(key.keyframes[0], full.keyframes[0])  # the same state, drawn alike
    assert not np.array_equal(key.keyframes[0], key.keyframes[1])  # the release is not the start


def test_video_setting_reads_booleans():
    assert FlightConfig(video=True).video == "full" and FlightConfig(video=False).video == "none"
    with pytest.raises(ValueError):
        FlightConfig(video="sometimes")
