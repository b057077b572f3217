"""Constants shared by tests and fixtures."""

SMALL = {"seed": 0, "n_tasks": 4, "noise": "realistic", "width": 320, "height": 240}
"""The small benchmark of the session fixture ``small_bench``: one task per class, 320x240."""


def hand_ee_path(gt, up: float = 0.12, speed: float = 0.3, n: int = 40):
    """(t (T,), Ts_world_ee (T, 4, 4)): up to a safe height, over the goal, straight down, turning on the
    way (min-jerk legs at about ``speed`` m/s): the EE poses that put the benchmark's true object on its goal."""
    import numpy as np

    from artifacts.geometry import inv_T, slerp_batch

    Te0 = gt.T_world_ee_start
    To0 = Te0 @ inv_T(gt.T_world_ee_grasp) @ gt.T_world_obj_view
    Teg = gt.T_world_obj_goal @ inv_T(To0) @ Te0
    z = max(Te0[2, 3], Teg[2, 3] + up)
    pts = [Te0[:3, 3], [*Te0[:2, 3], z], [*Teg[:2, 3], z], Teg[:3, 3]]
    P, ts, t = [], [], 0.0
    for a, b in zip(pts[:-1], pts[1:]):
        a, b = np.asarray(a), np.asarray(b)
        dur = max(1.0, 1.875 * np.linalg.norm(b - a) / speed)
        for s in np.linspace(0, 1, n)[(1 if P else 0):]:
            P.append(a + s ** 3 * (10 - 15 * s + 6 * s * s) * (b - a))
            ts.append(t + s * dur)
        t += dur
    ts = np.array(ts)
    u = np.clip(ts / (0.8 * ts[-1]), 0, 1)
    Ts = np.repeat(np.eye(4)[None], len(P), axis=0)
    Ts[:, :3, :3] = slerp_batch(Te0[:3, :3], Teg[:3, :3], u ** 3 * (10 - 15 * u + 6 * u * u))
    Ts[:, :3, 3] = P
    return ts, Ts
