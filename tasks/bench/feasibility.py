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

from tasks.seed_path import SeedPathConfig, descent_heights

__all__ = ["AMClearance", "Feasibility", "check_task", "main"]

UP = np.array([0.0, 0.0, 1.0])
DEFAULT_TURNS = (0.0, *SeedPathConfig().goal_yaw_search_deg)
"""The goal turns the planner tries, degrees, in its order (unturned first)."""


@dataclass(frozen=True)
class Feasibility:
    feasible: bool
    turn_deg: float | None
    """The first turn (search order) at which the AM clears the scene; None when none does."""
    blocked_by: str
    """At the unturned goal: ``"am_part|scene_geom"`` pairs too close, empty when it is free."""


class AMClearance:
    """The AM's own MuJoCo model in a task's true world, for clearance queries at goal poses.

    Args:
        spec: world spec (``sim/world.json``; tasks.sim.world).
        robot: the robot config (tasks.robot.load_robot).
        T_obj_ee: (4, 4) the grasp, EE in the object frame (rigid while held).
        c_obj: (3,) the object's true centroid in its own frame (turns are about the vertical through it).
        clearance_m: AM parts within this distance of a scene geom count as blocked.
        frame_clearance_m: the same for the frame (body, rotor arms, rotors), when it needs more room than
            the manipulator, whose palm comes within centimetres of the support by design; None: as
            ``clearance_m``.
        descent_m: the final descent's height above the goal, checked at 1/2 and all of it (the goal itself
            always); None: the planner's pre-goal heights (``seed_path.descent_heights``), the first whose
            descent is clear counts, as the planner takes the first that fits under the board above.
    """

    def __init__(self, spec: dict, robot, T_obj_ee: np.ndarray, c_obj, clearance_m: float = 0.03,
                 descent_m: float | None = None, frame_clearance_m: float | None = None):
        import mujoco

        from artifacts.geometry import make_T
        from tasks.robot import T_base_ee_nominal
        from tasks.sim.am_model import AM_BASE, ARM_JOINTS, FINGER_JOINTS, AMModelConfig, compose_world
        from tasks.sim.world import world_xml

        # The object itself is not checked (it touches its support and the fingers by design): out of the way.
        xml, assets = world_xml(spec, make_T(t=[50.0, 50.0, -20.0]), free_object=True)
        m = mujoco.MjModel.from_xml_string(compose_world(xml, robot, AMModelConfig(), np.eye(4)), assets)
        d = mujoco.MjData(m)
        base = m.body(AM_BASE).id
        is_am = m.body_rootid[m.geom_bodyid] == base
        is_obj = m.geom_bodyid == m.body("object").id
        fingers = np.isin(m.geom_bodyid, [m.body(f).id for f in FINGER_JOINTS])
        # Distances pair by pair (mj_geomDistance): contact margins are not honoured by every collider pair.
        self._am_geoms = np.flatnonzero(is_am & ~fingers)
        self._scene_geoms = np.flatnonzero(~is_am & ~is_obj)
        q_nom = np.array(robot.arm.nominal_joint_angles, float)
        self._T_base_ee = T_base_ee_nominal(robot)
        self._qa = m.jnt_qposadr[m.body_jntadr[base]]
        for name, q in zip(ARM_JOINTS, q_nom):
            d.qpos[m.jnt_qposadr[m.joint(name).id]] = q
        self._names = [m.geom(i).name or f"geom{i}" for i in range(m.ngeom)]
        frame = np.array([n.startswith(("am/body", "am/arm", "am/rotor")) for n in self._names])
        fc = clearance_m if frame_clearance_m is None else frame_clearance_m
        self._margin = np.where(frame, fc, clearance_m)
        self._m, self._d = m, d
        self.T_obj_ee = np.asarray(T_obj_ee, float)
        self.c_obj = np.asarray(c_obj, float)
        self.descents_m = (descent_heights(SeedPathConfig()) if descent_m is None
                           else np.array([float(descent_m)]))

    def blocked(self, T_world_obj_goal: np.ndarray, T_obj_ee: np.ndarray | None = None) -> list[str]:
        """``"am_part|scene_geom"`` pairs closer than the clearance with the object at the goal or above it,
        held by the grasp ``T_obj_ee`` (None: the one given at construction)."""
        import mujoco

        from artifacts.geometry import quat_wxyz_from_matrix, rotation_about_axis
        from tasks.sim.controllers import base_target_from_ee

        m, d, qa = self._m, self._d, self._qa
        T_obj_ee = self.T_obj_ee if T_obj_ee is None else np.asarray(T_obj_ee, float)

        def near(dz: float) -> set[str]:
            T_ee = T_world_obj_goal @ T_obj_ee
            T_ee[2, 3] += dz
            p, yaw = base_target_from_ee(T_ee, self._T_base_ee)
            d.qpos[qa:qa + 3] = p
            d.qpos[qa + 3:qa + 7] = quat_wxyz_from_matrix(rotation_about_axis(UP, yaw))
            mujoco.mj_kinematics(m, d)
            out = set()
            for a in self._am_geoms:
                c = float(self._margin[a])
                for g in self._scene_geoms:
                    if mujoco.mj_geomDistance(m, d, int(a), int(g), c, None) < c:
                        out.add(f"{self._names[a]}|{self._names[g]}")
            return out

        hit = near(0.0)
        if hit:
            return sorted(hit)
        for h in self.descents_m:  # the first descent that is clear, as the planner's pre-goal
            hit = near(h / 2) | near(h)
            if not hit:
                return []
        return sorted(hit)

    def check(self, T_world_obj_goal: np.ndarray, turns_deg=DEFAULT_TURNS, T_obj_ee: np.ndarray | None = None
              ) -> Feasibility:
        """The first turn of the goal (about the vertical through the centroid) at which the AM is clear
        (``T_obj_ee``: as in ``blocked``)."""
        from artifacts.geometry import make_T, rotation_about_axis

        c_goal = T_world_obj_goal[:3, :3] @ self.c_obj + T_world_obj_goal[:3, 3]
        first = None
        for turn in turns_deg:
            R = rotation_about_axis(UP, np.radians(turn)) @ T_world_obj_goal[:3, :3]
            hit = self.blocked(make_T(R, c_goal - R @ self.c_obj), T_obj_ee)
            if first is None:
                first = hit
            if not hit:
                return Feasibility(True, float(turn), ", ".join(first))
        return Feasibility(False, None, ", ".join(first or []))


def check_task(task_dir, turns_deg=DEFAULT_TURNS, clearance_m: float = 0.03, descent_m: float | None = None,
               frame_clearance_m: float | None = None) -> Feasibility:
    """Whether the AM at its nominal arm posture can hold the object at the task's true goal (see module)."""
    import yaml

    from artifacts.geometry import inv_T
    from tasks.bench.scoring import load_ground_truth
    from tasks.robot import load_robot
    from tasks.sim.world import load_world_spec

    task_dir = Path(task_dir)
    gt = load_ground_truth(task_dir)
    robot = load_robot(yaml.safe_load((task_dir / "task.yaml").read_text())["robot"])
    T_obj_ee = inv_T(gt.T_world_obj_view) @ gt.T_world_ee_grasp  # the grasp is rigid
    am = AMClearance(load_world_spec(task_dir), robot, T_obj_ee, gt.true_centroid_obj, clearance_m, descent_m,
                     frame_clearance_m)
    return am.check(np.asarray(gt.T_world_obj_goal, float), turns_deg)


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
