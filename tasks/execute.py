"""Stage ``execute``: fly the object flow with the AM in the task's true MuJoCo world (paper III-D).

The simulation is "reality": it builds the true world from ``sim/world.json`` (scene and the object's
true shape) and starts with the object gripped at its true pose (``T_world_obj_start``, which equals
``T_world_ee_start @ inv(T_world_ee_grasp) @ T_world_obj_view``). Nothing is steered by the ground
truth; the stage's own verdict compares the result with the *planned* goal (the flow's last object
pose), while the scorer calls ``tasks.sim.verdict.judge_placement(report, ground_truth)``.

Storage: the stage is pure and returns an ``ExecutionReport`` that carries the telemetry arrays, the
MCAP bytes (``mcap``) and the MP4 bytes (``video``); ``ExecutionReport.files()`` names them
(``flight.mcap``, ``flight.mp4``) for the store to write into the stage folder, so ``mcap_path`` is
``execute/flight.mcap`` relative to the run folder.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field

from artifacts.execution import ExecutionReport
from artifacts.flow import ObjectFlow
from artifacts.geometry import inv_T, matrix_from_quat_wxyz
from artifacts.grounding import Clouds, GoalImage
from artifacts.inputs import TaskInputs
from tasks.config_io import Section
from tasks.sim.am_model import AMModelConfig
from tasks.sim.controllers import ControllerConfig
from tasks.sim.flight import PHASES, FlightConfig, RealismConfig, Telemetry
from tasks.sim.verdict import Goal, judge_placement
from tasks.sim.world import NoTrueWorld

__all__ = ["ExecuteConfig", "execute", "simulate_flow", "NoTrueWorld"]


class ExecuteConfig(Section):
    target: Literal["sim"] = "sim"
    """Where to fly: ``sim`` (MuJoCo). MAVLink vehicles are driven by ``aeroplace execute --target``."""
    model: AMModelConfig = AMModelConfig()
    """AM model (arm masses, servos, gripper, rotor lag)."""
    controller: ControllerConfig = ControllerConfig()
    """Base SE(3) controller gains and arm IK."""
    realism: RealismConfig = RealismConfig()
    """Estimation noise, rotor noise, wind (on at modest levels by default)."""
    flight: FlightConfig = FlightConfig()
    """Placement sequence timing, abort limits, video."""
    mcap: bool = True
    """Record the flight to MCAP bytes in the report."""
    release_tol_m: float = Field(0.05, gt=0)
    """Largest distance of the resting centroid from the goal for success, metres."""


def _video_bytes(frames: list[np.ndarray], fps: float) -> bytes:
    import cv2

    if not frames:
        return b""
    h, w = frames[0].shape[:2]
    fd, path = tempfile.mkstemp(suffix=".mp4")
    os.close(fd)
    try:
        vw = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (w, h))
        for f in frames:
            vw.write(np.ascontiguousarray(f[..., ::-1]))  # RGB -> BGR
        vw.release()
        return Path(path).read_bytes()
    finally:
        Path(path).unlink(missing_ok=True)


def chase_renderer(model, video_size: tuple[int, int]):
    """A ``mujoco.Renderer`` for the chase video of ``video_size`` (width, height) px.

    Rendering was most of a flight's CPU time (Mesa, no GPU), about 55 ms a frame; the video looks the
    same at 23 ms (tasks/bench figures in the commit). It is drawn without multisampling (at this size and
    after MP4 compression the edges look alike), with a shadow map of about the video's own size rather
    than the scene camera's 2048, and with the floor and walls drawn as 0.5 m tiles instead of 0.1 m ones:
    a plane's third size is only its drawing grid (for per-vertex lighting), 86,000 quads a frame here.
    ``model`` is the flight's own; physics does not read these."""
    import mujoco

    w, h = video_size
    model.vis.quality.offsamples = 0
    model.vis.quality.shadowsize = min(int(model.vis.quality.shadowsize), 1 << int(np.ceil(np.log2(max(w, h)))))
    planes = model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE
    model.geom_size[planes, 2] = np.maximum(model.geom_size[planes, 2], 0.5)
    return mujoco.Renderer(model, h, w)


def simulate_flow(model, robot, t_ref, Ts_world_ee, T_world_base0, q0, cfg: ExecuteConfig,
                  joint_angles=None) -> Telemetry:
    """Fly ``Ts_world_ee`` (T, 4, 4) at times ``t_ref`` (T,) in ``model`` (AM composed in), the arm at the flow's
    ``joint_angles`` (T, J) (None: the nominal posture); telemetry."""
    from tasks.sim.flight import AMSim, fly_placement

    sim = AMSim(model, robot, cfg.controller, cfg.realism, grip=cfg.model.grip)
    renderer = None
    if cfg.flight.video != "none":
        try:
            renderer = chase_renderer(model, cfg.flight.video_size)
        except Exception as e:  # no OpenGL here: fly and judge anyway, without the video
            import warnings

            warnings.warn(f"execute: no chase video, MuJoCo cannot render ({e}; MUJOCO_GL=egl renders headless)",
                          stacklevel=2)
    try:
        return fly_placement(sim, np.asarray(t_ref, float), np.asarray(Ts_world_ee, float), T_world_base0, q0,
                             cfg.flight, renderer, joint_angles)
    finally:
        if renderer is not None:
            renderer.close()


def report_from_telemetry(tel: Telemetry, goal: Goal, cfg: ExecuteConfig, target: str = "sim",
                          scene: dict | None = None, metadata: dict | None = None) -> ExecutionReport:
    """Pack telemetry into an ``ExecutionReport``, judged against ``goal``, with MCAP and video bytes.

    ``scene``: ``FlightRecorder.scene`` keyword arguments (images, clouds, the flow) for the MCAP's 3-D
    panel; ``metadata``: str -> str for its ``flight`` record."""
    A = tel.arrays()
    ee_err = np.linalg.norm(A["ee_pose"][:, :3] - A["ee_target"][:, :3], axis=1)
    track = (A["phase"] >= 1) & (A["phase"] <= 2)
    e = ee_err[track] if track.any() else ee_err
    obj = A["obj_pose"]
    R_goal = np.asarray(goal.T_world_obj_goal)[:3, :3]
    c = np.asarray(goal.true_centroid_obj, float)
    R_end = matrix_from_quat_wxyz(obj[-1, 3:])
    c_end = R_end @ c + obj[-1, :3]
    c_goal = R_goal @ c + np.asarray(goal.T_world_obj_goal)[:3, 3]
    kf = np.stack(tel.keyframes) if tel.keyframes else np.zeros((0, 1, 1, 3), np.uint8)
    rep = ExecutionReport(
        target=target, success=False, reason="", t=A["t"], base_pose=A["base_pose"], joints=A["joints"],
        ee_pose=A["ee_pose"], obj_pose=obj, ee_error_rms_m=float(np.sqrt(np.mean(e ** 2))),
        ee_error_max_m=float(e.max()), release_error_m=float(np.linalg.norm(c_end - c_goal)),
        mcap_path="execute/flight.mcap" if cfg.mcap else "", ee_target=A["ee_target"], thrust_cmd=A["thrust_cmd"],
        joint_cmd=A["joint_cmd"], gripper_opening=A["gripper_opening"], phase=A["phase"], contact_t=A["contact_t"],
        contact_pairs=list(tel.contact_pairs), final_contacts=list(tel.final_contacts), t_release=float(tel.t_release),
        diverged=bool(tel.diverged), max_slip_m=float(tel.max_slip_m),
        obj_speed_final_mps=float(tel.obj_speed_final_mps),
        obj_tilt_final_deg=float(np.degrees(np.arccos(np.clip(R_end[:, 2] @ R_goal[:, 2], -1, 1)))),
        sim_time_s=float(tel.sim_time_s), mcap=np.zeros(0, np.uint8),
        video=np.frombuffer(_video_bytes(tel.frames, cfg.flight.video_fps), np.uint8).copy(), keyframes=kf)
    ok, reason = judge_placement(rep, goal, max_dist_m=cfg.release_tol_m)
    events = [(float(A["t"][i]), f"phase:{PHASES[A['phase'][i]]}") for i in range(len(A["t"]))
              if i == 0 or A["phase"][i] != A["phase"][i - 1]]
    events.append((float(A["t"][-1]), f"verdict:{reason}"))
    from dataclasses import replace

    rep = replace(rep, success=ok, reason=reason)
    if cfg.mcap:
        from artifacts.mcap_log import flight_mcap_bytes

        rep = replace(rep, mcap=np.frombuffer(flight_mcap_bytes(rep, events, scene=scene, metadata=metadata),
                                              np.uint8).copy())
    return rep


def execute(flow: ObjectFlow, task: TaskInputs, task_dir, clouds: Clouds | None = None,
            goal_image: GoalImage | None = None, cfg: ExecuteConfig = ExecuteConfig()) -> ExecutionReport:
    """Execute ``flow`` for ``task`` in the true world of ``task_dir`` (``sim/world.json``); the report.

    The AM starts at the task's gripper state (base pose, joint angles) with the object gripped, hovers
    until settled, tracks ``flow.Ts_world_ee`` on ``flow.t``, holds, opens the gripper, retreats and
    lets ``cfg.flight.after_release_s`` pass. ``clouds`` and ``goal_image`` (optional) go into the flight
    record with the scene image and the flow, so its 3-D panel shows what the flight was planned on.
    """
    import mujoco

    from tasks.robot import load_robot
    from tasks.sim.am_model import compose_world
    from tasks.sim.objects import get_object
    from tasks.sim.world import load_world_spec, world_xml

    if flow.Ts_world_ee.ndim != 3 or flow.Ts_world_ee.shape[1:] != (4, 4) or flow.t.shape != flow.Ts_world_ee.shape[:1]:
        raise ValueError(f"flow: Ts_world_ee {flow.Ts_world_ee.shape} and t {flow.t.shape} do not match")
    if len(flow.t) < 2 or np.any(np.diff(flow.t) <= 0):
        raise ValueError("flow.t must be strictly increasing with at least 2 samples")
    robot = load_robot(task.robot)
    spec = load_world_spec(task_dir)
    T_obj0 = np.asarray(spec["T_world_obj_start"], float)
    xml, assets = world_xml(spec, T_obj0, free_object=True)
    T_base0 = np.asarray(task.gripper.T_world_base, float)
    model = mujoco.MjModel.from_xml_string(compose_world(xml, robot, cfg.model, T_base0), assets)
    tel = simulate_flow(model, robot, flow.t, flow.Ts_world_ee, T_base0, np.asarray(task.gripper.joint_angles, float),
                        cfg, flow.joint_angles)
    # The planned goal of the object as simulated: the flow's rigid motion (start to end, in the pipeline's
    # object frame) applied to the object's true start pose, the frame MuJoCo reports it in.
    Ts_obj = np.asarray(flow.Ts_world_obj, float)
    T_motion = Ts_obj[-1] @ inv_T(Ts_obj[0])
    goal = Goal(T_motion @ T_obj0, get_object(spec["object"]["id"]).true_centroid_obj())
    return report_from_telemetry(tel, goal, cfg, scene=flight_scene(flow, task, clouds, goal_image),
                                 metadata=flight_metadata(flow, task, clouds, goal_image))


def flight_scene(flow: ObjectFlow, task: TaskInputs, clouds: Clouds | None, goal_image: GoalImage | None) -> dict:
    """``FlightRecorder.scene`` arguments: scene and goal images, scene and object clouds, the flow's centroid path."""
    return {"scene_rgb": task.scene_view.rgb, "goal_rgb": None if goal_image is None else goal_image.rgb,
            "P_world": None if clouds is None else clouds.P_world, "P_obj": None if clouds is None else clouds.P_obj,
            "Ps_flow": np.asarray(flow.P, float)}


def flight_metadata(flow: ObjectFlow, task: TaskInputs, clouds, goal_image) -> dict[str, str]:
    """The record's ``flight`` metadata: task, target and the content hashes of the artifacts it flew."""
    import json

    from artifacts.store import artifact_hash

    hashes = {name: artifact_hash(a) for name, a in (("load_task", task), ("refine_flow", flow),
                                                       ("lift_clouds", clouds), ("foresight", goal_image))
              if a is not None}
    return {"task_id": task.task_id, "input_hashes": json.dumps(hashes, sort_keys=True)}
