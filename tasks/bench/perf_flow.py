"""Timing of ``seed_path`` + ``refine_flow`` on small synthetic scenes (not a test).

Run ``python -m tasks.bench.perf_flow``.

The scene builders here (box surfaces sampled with a seeded RNG) are shared with the unit tests:
``shelf_case`` (the straight line to a lower shelf would hit the board above), ``gap_case`` (a wall
with a narrow slot between two boxes), ``enclosed_case`` (the goal inside a closed cage), and
``table_case`` (a plain tabletop placement from above).
"""

from __future__ import annotations

import time

import numpy as np

from artifacts.geometry import inv_T, make_T, transform_points
from artifacts.grounding import Clouds, Placement
from artifacts.inputs import CameraView, GripperState, TaskInputs
from tasks.robot import T_base_ee_nominal, load_robot

__all__ = ["box_surface", "make_case", "shelf_case", "counter_case", "gap_case", "enclosed_case", "table_case", "main"]

R_EE_DOWN = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # EE x axis down (nominal arm)


def box_surface(lo, hi, spacing: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Points (K, 3) and outward normals (K, 3) sampled uniformly on the surface of the box [lo, hi]."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    ext = hi - lo
    P, N = [], []
    for ax in range(3):
        a, b = [i for i in range(3) if i != ax]
        area = ext[a] * ext[b]
        n = max(4, int(area / spacing ** 2))
        for side in (0, 1):
            Q = lo + rng.random((n, 3)) * ext
            Q[:, ax] = hi[ax] if side else lo[ax]
            nn = np.zeros((n, 3))
            nn[:, ax] = 1.0 if side else -1.0
            P.append(Q)
            N.append(nn)
    return np.concatenate(P), np.concatenate(N)


def _task(T_world_base: np.ndarray, robot_name: str = "tarot650") -> TaskInputs:
    robot = load_robot(robot_name)
    z = np.zeros((4, 4), np.float32)
    view = CameraView(rgb=np.zeros((4, 4, 3), np.uint8), depth=z, T_world_cam=np.eye(4))
    return TaskInputs(task_id="synthetic_flow", instruction="place the box", object_name="box", scene_name="synthetic",
                      K=np.eye(3), width=4, height=4, object_view=view, scene_view=view,
                      gripper=GripperState(T_world_base=T_world_base,
                                           joint_angles=np.array(robot.arm.nominal_joint_angles),
                                           T_world_ee_grasp=np.eye(4)), robot=robot_name,
                      robot_config_sha256="synthetic")


def make_case(boxes: list[tuple], p_start, p_goal_bottom, n_obj: int = 2048, size=(0.08, 0.08, 0.10),
              spacing: float = 0.01, seed: int = 0, robot: str = "tarot650",
              heading_rad: float = 0.0) -> tuple[Placement, Clouds, TaskInputs]:
    """A synthetic placement: scene ``boxes`` [(lo, hi)], the object box of ``size`` gripped with its centre
    at ``p_start`` and set with its bottom centre at ``p_goal_bottom`` (the scene's box top there), by
    ``robot`` with its base headed ``heading_rad`` from world x."""
    rng = np.random.default_rng(seed)
    P, N = zip(*[box_surface(lo, hi, spacing, rng) for lo, hi in boxes])
    P_world, N_world = np.concatenate(P), np.concatenate(N)
    half = np.asarray(size) / 2
    P_o, _ = box_surface(-half, half, 0.005, rng)
    P_o = P_o[rng.choice(len(P_o), n_obj, replace=len(P_o) < n_obj)]
    robot_cfg = load_robot(robot)
    T_grip = make_T(np.eye(3), p_start)
    # The EE holds the object 3 cm below its top; the base follows from the nominal arm.
    c, s = np.cos(heading_rad), np.sin(heading_rad)
    R_ee = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ R_EE_DOWN
    T_world_ee = make_T(R_ee, np.asarray(p_start) + [0, 0, half[2] - 0.03])
    T_base_ee = T_base_ee_nominal(robot_cfg)
    T_world_base = T_world_ee @ inv_T(T_base_ee)
    T_goal = make_T(np.eye(3), np.asarray(p_goal_bottom) + [0, 0, half[2]])
    g = np.asarray(p_goal_bottom)
    contact = np.c_[g[:2] + rng.uniform(-half[:2], half[:2], (50, 2)), np.full(50, g[2])]
    pl = Placement(T_world_ee=T_world_ee, P_obj_grip=transform_points(T_grip, P_o), T_world_obj_grip=T_grip,
                   T_world_obj_goal=T_goal, P_obj_goal=transform_points(T_goal, P_o), yaw_correction_rad=0.0,
                   P_contact=contact, grounding="contact")
    cl = Clouds(P_obj=pl.P_obj_grip, P_obj_gen=pl.P_obj_goal, P_world=P_world, N_world=N_world, voxel_m=0.005,
                world_voxel_m=spacing)
    return pl, cl, _task(T_world_base, robot)


def shelf_case(n_obj: int = 2048):
    """Goal on the middle board of a shelf 0.35 m below the next board; start above and in front, so the
    straight line to the pre-goal cuts the upper board's front edge."""
    W, D, t = 0.8, 0.35, 0.02
    boxes = [((-W / 2, 0.0, 0.80 - t), (W / 2, D, 0.80)), ((-W / 2, 0.0, 1.15), (W / 2, D, 1.15 + t)),
             ((-W / 2, 0.0, 0.55 - t), (W / 2, D, 0.55)), ((-W / 2, D, 0.5), (W / 2, D + 0.01, 1.4))]
    return make_case(boxes, (0.0, -0.35, 1.30), (0.0, 0.20, 0.80), n_obj)


def inner_shelf_case(n_obj: int = 2048, robot: str = "tarot650_reach", size=(0.08, 0.08, 0.08), goal_y: float = 0.18):
    """Goal on the middle level of a 3-level shelf (boards 0.30 m apart, 0.35 m deep, open towards -y),
    ``goal_y`` inside it; the AM starts 0.5 m in front of the unit, above the goal level, headed into it."""
    W, D, t = 0.8, 0.35, 0.02
    boxes = [((-W / 2, 0.0, z - t), (W / 2, D, z)) for z in (0.40, 0.70, 1.00)]
    boxes += [((-W / 2, D, 0.0), (W / 2, D + 0.01, 1.05)),  # back panel
              ((-W / 2 - t, 0.0, 0.0), (-W / 2, D, 1.05)), ((W / 2, 0.0, 0.0), (W / 2 + t, D, 1.05))]  # sides
    return make_case(boxes, (0.0, -0.5, 1.2), (0.0, goal_y, 0.70), n_obj, size=size, robot=robot,
                     heading_rad=np.pi / 2)


def counter_case(n_obj: int = 2048, counter_top_m: float = 0.80, robot: str = "tarot650_reach"):
    """``inner_shelf_case`` with a counter in front of the unit (0.2 m clear of its face, ``counter_top_m``
    high): at the nominal arm posture the AM's body, level with the gripper, meets its top on the way in, so
    the flow has to fly the base higher, the arm reaching down into the level (``arm.postures``)."""
    pl, cl, task = inner_shelf_case(n_obj, robot)
    rng = np.random.default_rng(1)
    P, N = box_surface((-0.9, -1.3, 0.0), (0.9, -0.2, counter_top_m), 0.01, rng)
    cl = Clouds(P_obj=cl.P_obj, P_obj_gen=cl.P_obj_gen, P_world=np.concatenate([cl.P_world, P]),
                N_world=np.concatenate([cl.N_world, N]), voxel_m=cl.voxel_m, world_voxel_m=cl.world_voxel_m)
    return pl, cl, task


def gap_case(n_obj: int = 2048):
    """A table with a 0.30 m tall wall of two boxes leaving a 0.16 m slot; the object goes from one side
    through the slot (not over: a roof board at the wall's top) to the other side."""
    boxes = [((-0.6, -0.6, 0.68), (0.6, 0.6, 0.70)),
             ((-0.6, -0.02, 0.70), (-0.08, 0.02, 1.00)), ((0.08, -0.02, 0.70), (0.6, 0.02, 1.00)),
             ((-0.6, -0.02, 1.00), (0.6, 0.02, 1.02))]
    return make_case(boxes, (0.0, -0.35, 0.82), (0.0, 0.30, 0.70), n_obj)


def enclosed_case(n_obj: int = 2048):
    """The goal inside a closed cage on the table: no path can exist."""
    boxes = [((-0.6, -0.6, 0.68), (0.6, 0.6, 0.70)),
             ((-0.15, 0.15, 0.70), (0.15, 0.17, 1.15)), ((-0.15, 0.43, 0.70), (0.15, 0.45, 1.15)),
             ((-0.17, 0.15, 0.70), (-0.15, 0.45, 1.15)), ((0.15, 0.15, 0.70), (0.17, 0.45, 1.15)),
             ((-0.17, 0.15, 1.15), (0.17, 0.45, 1.17))]
    return make_case(boxes, (0.0, -0.35, 1.35), (0.0, 0.30, 0.70), n_obj)


def table_case(n_obj: int = 2048):
    """A tabletop placement from above with a tall box beside the goal."""
    boxes = [((-0.6, -0.6, 0.68), (0.6, 0.6, 0.70)), ((0.12, 0.0, 0.70), (0.25, 0.2, 0.95))]
    return make_case(boxes, (-0.3, -0.5, 1.3), (0.0, 0.10, 0.70), n_obj)


def _time(fn, reps: int) -> tuple[float, float]:
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.percentile(ts, 50)), float(np.percentile(ts, 95))


def main(reps: int = 5) -> None:
    """Print p50/p95 of both stages per case, and refine_flow's growth with T and N."""
    from tasks.collision import SceneIndex
    from tasks.refine_flow import RefineFlowConfig, refine_flow
    from tasks.seed_path import SeedPathConfig, seed_path

    scfg, rcfg = SeedPathConfig(envelope="gripper"), RefineFlowConfig(envelope="gripper")
    print(f"{'case':<8} {'stage':<12} {'p50 s':>7} {'p95 s':>7}  notes")
    for name, case in (("shelf", shelf_case), ("gap", gap_case), ("table", table_case)):
        pl, cl, task = case()
        sp = seed_path(pl, cl, task, scfg)
        fl = refine_flow(sp, pl, cl, task, rcfg)
        p50, p95 = _time(lambda: seed_path(pl, cl, task, scfg), reps)  # noqa: B023
        print(f"{name:<8} {'seed_path':<12} {p50:7.3f} {p95:7.3f}  planner={sp.planner}")
        p50, p95 = _time(lambda: refine_flow(sp, pl, cl, task, rcfg), reps)  # noqa: B023
        print(f"{name:<8} {'refine_flow':<12} {p50:7.3f} {p95:7.3f}  iters={fl.n_iterations} converged={fl.converged} "
              f"valid={fl.flow_valid} clear={fl.min_clearance_m * 100:.1f} cm")
    pl, cl, task = shelf_case()
    sp = seed_path(pl, cl, task, scfg)
    print("\nrefine_flow on the shelf case, p50 s (N object points x T waypoints; N_collision <= 256)")
    for N in (512, 2048, 8192):
        pl, cl, task = shelf_case(N)
        row = [_time(lambda T=T: refine_flow(sp, pl, cl, task,  # noqa: B023
                                             RefineFlowConfig(envelope="gripper", n_waypoints=T)),
                     max(2, reps // 2))[0] for T in (32, 64, 128)]
        print(f"N={N:<5} " + "  ".join(f"T={T}: {v:.3f}" for T, v in zip((32, 64, 128), row)))
    print("\nQP solver, shelf case, T=64, p50 s")
    for solver in ("piqp", "osqp", "qpoases", "ipopt"):
        cfg = RefineFlowConfig(envelope="gripper", solver=solver)
        print(f"{solver:<8} {_time(lambda: refine_flow(sp, pl, cl, task, cfg), max(2, reps // 2))[0]:.3f}")  # noqa: B023
    print("\nscene distance query of 300 points (shelf scene)")
    idx = SceneIndex(cl.P_world, cl.N_world, 0.13, 0.02)
    Q = np.random.default_rng(0).uniform(cl.P_world.min(0), cl.P_world.max(0), (300, 3))
    for label, fn in (("near grid only", lambda: idx.near_mask(Q)), ("batched KNN", lambda: idx.nearest(Q)),
                      ("grid + KNN", lambda: idx.distances(Q))):
        t0 = time.perf_counter()
        for _ in range(200):
            fn()
        print(f"{label:<15} {(time.perf_counter() - t0) / 200 * 1e6:8.1f} us")
    t0 = time.perf_counter()
    SceneIndex(cl.P_world, cl.N_world, 0.13, 0.02)
    print(f"index build ({len(cl.P_world)} scene points): {time.perf_counter() - t0:.3f} s")


if __name__ == "__main__":
    main()
