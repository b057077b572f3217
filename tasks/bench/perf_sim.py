"""Real-time factor of the MuJoCo AM flight (a benchmark figure, printed by ``aeroplace bench perf``).

A hover of the bundled robot in a tiny world (floor only), flown by the same ``fly_placement`` the
``execute`` stage uses, once without and once with the chase-camera video; the factor is simulated
seconds over wall seconds. It is a speed figure, so no test asserts it: a busy machine changes it.
"""

from __future__ import annotations

import time

import numpy as np

__all__ = ["real_time_factor"]


def real_time_factor(hover_s: float = 4.0, video: bool = False, robot_name: str = "tarot650") -> dict:
    """``{"sim_s", "wall_s", "rtf"}`` of a ``hover_s`` hover with default realism (noise, lag, wind)."""
    import mujoco

    from artifacts.geometry import make_T
    from tasks.execute import chase_renderer
    from tasks.robot import T_world_ee_from_joints, load_robot
    from tasks.sim.am_model import AMModelConfig, compose_world, tiny_world_xml
    from tasks.sim.controllers import ControllerConfig
    from tasks.sim.flight import AMSim, FlightConfig, RealismConfig, fly_placement

    robot = load_robot(robot_name)
    q0 = np.array(robot.arm.nominal_joint_angles)
    T_base = make_T(np.eye(3), np.array([0.0, 0.0, 2.0]))
    T_ee = T_world_ee_from_joints(T_base, q0, robot)
    model = mujoco.MjModel.from_xml_string(compose_world(tiny_world_xml(table_top_z=None), robot, AMModelConfig(),
                                                         T_base))
    fc = FlightConfig(video=video, settle_min_s=1.0, after_release_s=0.5, open_s=0.1, hold_s=0.2)
    renderer = chase_renderer(model, fc.video_size) if video else None
    try:
        sim = AMSim(model, robot, ControllerConfig(), RealismConfig())
        t0 = time.perf_counter()
        tel = fly_placement(sim, np.array([0.0, hover_s]), np.stack([T_ee, T_ee]), T_base, q0, fc, renderer)
        wall = time.perf_counter() - t0
    finally:
        if renderer is not None:
            renderer.close()
    return {"sim_s": tel.sim_time_s, "wall_s": wall, "rtf": tel.sim_time_s / wall}
