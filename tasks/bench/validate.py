"""Physical validity of a generated task's ground truth (scorer side: reads ground_truth)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["GoalCheck", "check_goal", "main"]


@dataclass(frozen=True)
class GoalCheck:
    """Result of dropping the true object at its ground-truth goal pose and simulating it."""

    penetration_m: float
    """Deepest contact penetration at the goal pose before stepping (>= 0), metres."""
    displacement_m: float
    """How far the object moved in ``seconds`` of simulation, metres."""
    tilt_deg: float
    """Tilt of the object's z axis from world z after the simulation, degrees."""
    in_region: bool
    """Whether the ground-truth pose lies in the task's goal region on its support."""

    def ok(self, max_pen_m: float = 1e-3, max_disp_m: float = 0.005, max_tilt_deg: float = 2.0) -> bool:
        return (self.penetration_m <= max_pen_m and self.displacement_m < max_disp_m
                and self.tilt_deg < max_tilt_deg and self.in_region)


def check_goal(task_dir: Path, seconds: float = 2.0) -> GoalCheck:
    """Simulate the task's true object (free body) at ``T_world_obj_goal`` in its true world."""
    import mujoco

    from tasks.bench.scoring import in_goal_region, load_ground_truth
    from tasks.sim.world import OBJECT_BODY, build_world

    gt = load_ground_truth(task_dir)
    m = build_world(task_dir)  # object free, at its ground-truth goal pose
    data = mujoco.MjData(m)
    mujoco.mj_forward(m, data)
    body = m.body(OBJECT_BODY).id
    dists = [c.dist for c in data.contact[: data.ncon] if body in (m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2])]
    p0 = data.xpos[body].copy()
    for _ in range(int(seconds / m.opt.timestep)):
        mujoco.mj_step(m, data)
    tilt = float(np.degrees(np.arccos(np.clip(data.xmat[body].reshape(3, 3)[2, 2], -1, 1))))
    return GoalCheck(penetration_m=max(0.0, -min(dists, default=0.0)),
                     displacement_m=float(np.linalg.norm(data.xpos[body] - p0)), tilt_deg=tilt,
                     in_region=bool(in_goal_region(gt.T_world_obj_goal, gt)))


def main(argv: list[str] | None = None) -> int:
    """``python -m tasks.bench.validate DATASET_DIR``: check every task's goal, print the worst cases."""
    import sys

    root = Path((argv or sys.argv[1:])[0])
    dirs = sorted(p.parent for p in root.glob("*/task.yaml"))
    checks = {d.name: check_goal(d) for d in dirs}
    bad = [n for n, c in checks.items() if not c.ok()]
    worst = max(checks.items(), key=lambda kv: kv[1].displacement_m)
    print(f"{len(dirs)} tasks: {len(dirs) - len(bad)} at rest, collision-free and in their goal region; "
          f"max penetration {1000 * max(c.penetration_m for c in checks.values()):.2f} mm, "
          f"max displacement {1000 * worst[1].displacement_m:.2f} mm ({worst[0]}), "
          f"max tilt {max(c.tilt_deg for c in checks.values()):.2f} deg")
    for n in bad:
        print(f"  failed: {n}: {checks[n]}")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
