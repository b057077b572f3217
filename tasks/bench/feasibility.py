"""Can the robot do a benchmark task at all? (scorer side: reads ground_truth and the true world)

A goal can be right and still out of the aerial manipulator's reach: the rotors (1 m across) do not fit
under a shelf board, or hit the wall behind a top shelf. The check puts the AM's own MuJoCo model at the
ground-truth goal, holding the object as it was grasped, with the arm at its nominal posture (the
posture the planner's envelope and the execution assume), and asks MuJoCo for the contacts of its body,
rotors and arm within ``clearance_m`` of the true scene, at the goal and on the final descent above it.
The fingers are left out: here they are not opened to the object's width, and a flat object's grasp
brings them to its own support by design. Like the planner it may turn the goal about the vertical through the object's
centroid (``turns_deg``, the planner's search order); the AM turns with it.

``python -m tasks.bench.feasibility DATASET_DIR [OUT.json]`` prints the feasible tasks per class (and
writes each task's answer): the ceiling for flow success with this robot, so flow failures are read
against what the robot could have done.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["Feasibility", "check_task", "main"]

UP = np.array([0.0, 0.0, 1.0])
DEFAULT_TURNS = (0.0, 15.0, -15.0, 30.0, -30.0, 45.0, -45.0, 60.0, -60.0, 90.0, -90.0, 135.0, -135.0, 180.0)


@dataclass(frozen=True)
class Feasibility:
    feasible: bool
    turn_deg: float | None
    """The first turn (search order) at which the AM clears the scene; None when none does."""
    blocked_by: str
    """At the unturned goal: ``"am_part|scene_geom"`` pairs too close, empty when it is free."""


def check_task(task_dir, turns_deg=DEFAULT_TURNS, clearance_m: float = 0.03, descent_m: float = 0.10) -> Feasibility:
    """Whether the AM at its nominal arm posture can hold the object at the task's true goal (see module)."""
    import mujoco
    import yaml

    from artifacts.geometry import inv_T, make_T, quat_wxyz_from_matrix, rotation_about_axis
    from tasks.bench.scoring import load_ground_truth
    from tasks.robot import T_world_ee_from_joints, load_robot
    from tasks.sim.am_model import AM_BASE, ARM_JOINTS, FINGER_JOINTS, AMModelConfig, compose_world
    from tasks.sim.controllers import base_target_from_ee
    from tasks.sim.world import load_world_spec, world_xml

    task_dir = Path(task_dir)
    gt = load_ground_truth(task_dir)
    robot = load_robot(yaml.safe_load((task_dir / "task.yaml").read_text())["robot"])
    spec = load_world_spec(task_dir)
    # The object itself is not checked (it touches its support and the fingers by design): out of the way.
    xml, assets = world_xml(spec, make_T(t=[50.0, 50.0, -20.0]), free_object=True)
    m = mujoco.MjModel.from_xml_string(compose_world(xml, robot, AMModelConfig(), np.eye(4)), assets)
    d = mujoco.MjData(m)
    base = m.body(AM_BASE).id
    root = m.body_rootid[m.geom_bodyid]
    is_am = root == base
    is_obj = m.geom_bodyid == m.body("object").id
    fingers = np.isin(m.geom_bodyid, [m.body(f).id for f in FINGER_JOINTS])
    # Distances pair by pair (mj_geomDistance): contact margins are not honoured by every collider pair.
    am_geoms = np.flatnonzero(is_am & ~fingers)
    scene_geoms = np.flatnonzero(~is_am & ~is_obj)
    q_nom = np.array(robot.arm.nominal_joint_angles, float)
    T_base_ee = T_world_ee_from_joints(np.eye(4), q_nom, robot)
    jb = m.body_jntadr[base]
    qa = m.jnt_qposadr[jb]
    for name, q in zip(ARM_JOINTS, q_nom):
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = q
    names = [m.geom(i).name or f"geom{i}" for i in range(m.ngeom)]
    T_obj_ee = inv_T(gt.T_world_obj_view) @ gt.T_world_ee_grasp  # the grasp is rigid
    c_obj = np.asarray(gt.true_centroid_obj, float)
    c_goal = gt.T_world_obj_goal[:3, :3] @ c_obj + gt.T_world_obj_goal[:3, 3]

    def blocked(T_goal: np.ndarray) -> list[str]:
        out = set()
        for dz in np.linspace(0.0, descent_m, 3):
            T_ee = T_goal @ T_obj_ee
            T_ee[2, 3] += dz
            p, yaw = base_target_from_ee(T_ee, T_base_ee)
            d.qpos[qa:qa + 3] = p
            d.qpos[qa + 3:qa + 7] = quat_wxyz_from_matrix(rotation_about_axis(UP, yaw))
            mujoco.mj_kinematics(m, d)
            for a in am_geoms:
                for g in scene_geoms:
                    if mujoco.mj_geomDistance(m, d, int(a), int(g), clearance_m, None) < clearance_m:
                        out.add(f"{names[a]}|{names[g]}")
        return sorted(out)

    first = None
    for turn in turns_deg:
        R = rotation_about_axis(UP, np.radians(turn)) @ gt.T_world_obj_goal[:3, :3]
        hit = blocked(make_T(R, c_goal - R @ c_obj))
        if turn == turns_deg[0]:
            first = hit
        if not hit:
            return Feasibility(True, float(turn), ", ".join(first))
    return Feasibility(False, None, ", ".join(first or []))


def main(argv: list[str] | None = None) -> int:
    """``python -m tasks.bench.feasibility DATASET_DIR [OUT.json]``: feasible tasks per class, the blocked ones."""
    import json
    import sys
    from collections import defaultdict

    args = argv if argv is not None else sys.argv[1:]
    if len(args) not in (1, 2) or not Path(args[0]).is_dir():
        print("usage: python -m tasks.bench.feasibility DATASET_DIR [OUT.json]", file=sys.stderr)
        return 2
    dirs = sorted(p.parent for p in Path(args[0]).glob("*/task.yaml"))
    per, out = defaultdict(lambda: [0, 0]), {}
    for t in dirs:
        f = check_task(t)
        out[t.name] = {"feasible": f.feasible, "turn_deg": f.turn_deg, "blocked_by": f.blocked_by}
        cls = t.name.split("_", 1)[1]
        per[cls][0] += f.feasible
        per[cls][1] += 1
        if not f.feasible:
            print(f"{t.name}: no turn clears the AM ({f.blocked_by})")
    for cls, (ok, n) in sorted(per.items()):
        print(f"{cls}: {ok} of {n} feasible")
    print(f"all: {sum(v[0] for v in per.values())} of {sum(v[1] for v in per.values())} feasible")
    if len(args) == 2:
        tmp = Path(args[1]).with_suffix(".tmp")
        tmp.write_text(json.dumps(out, indent=1))
        tmp.replace(args[1])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
