"""Time parameterisation of a waypoint path within speed, acceleration and yaw-rate limits (from rest to rest).

Used by ``refine_flow`` on the end-effector path; pure numpy.
"""

from __future__ import annotations

import numpy as np

__all__ = ["time_stamps"]


def time_stamps(P_ee: np.ndarray, yaw: np.ndarray, v_max: float, a_max: float, w_max: float) -> np.ndarray:
    """(T,) seconds along the waypoints ``P_ee`` (T, 3) metres with yaw (T,) rad, from rest to rest.

    Trapezoidal along arc length (forward/backward passes ``v^2 <= v0^2 + 2 a ds``, corner speeds
    ``<= sqrt(a / curvature)``, segment times at least ``|dyaw| / w_max``), then one uniform slow-down so the
    finite-difference vector acceleration (segment-midpoint velocities, rest at both ends) is <= ``a_max``.
    """
    dP = np.diff(P_ee, axis=0)
    ds = np.linalg.norm(dP, axis=1)
    n = len(P_ee)
    vlim = np.full(n, v_max)
    vlim[[0, -1]] = 0.0
    u = dP / np.maximum(ds, 1e-12)[:, None]
    for k in range(1, n - 1):
        theta = np.arccos(np.clip(u[k - 1] @ u[k], -1, 1)) if ds[k - 1] > 1e-9 and ds[k] > 1e-9 else 0.0
        kappa = theta / max(0.5 * (ds[k - 1] + ds[k]), 1e-9)
        if kappa > 1e-9:
            vlim[k] = min(vlim[k], np.sqrt(a_max / kappa))
    v = vlim.copy()
    for k in range(n - 1):
        v[k + 1] = min(v[k + 1], np.sqrt(v[k] ** 2 + 2 * a_max * ds[k]))
    for k in range(n - 2, -1, -1):
        v[k] = min(v[k], np.sqrt(v[k + 1] ** 2 + 2 * a_max * ds[k]))
    dt = 2 * ds / np.maximum(v[:-1] + v[1:], 1e-9)
    dt = np.maximum(dt, np.abs(np.diff(yaw)) / w_max)
    dt = np.maximum(dt, 1e-3)  # a zero-length, zero-yaw segment still takes a tick
    V = np.vstack([np.zeros(3), dP / dt[:, None], np.zeros(3)])
    tau = np.r_[dt[0] / 2, 0.5 * (dt[:-1] + dt[1:]), dt[-1] / 2]
    a = np.linalg.norm(np.diff(V, axis=0), axis=1) / tau
    scale = max(1.0, np.sqrt(a.max() / a_max) * (1 + 1e-9), (np.linalg.norm(V, axis=1).max() / v_max) * (1 + 1e-9))
    return np.r_[0.0, np.cumsum(dt * scale)]
