"""Artifact of ``execute``: what happened when the flow was flown."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from artifacts.store import register_artifact

__all__ = ["ExecutionReport"]


@register_artifact
@dataclass(frozen=True)
class ExecutionReport:
    """``execute``: telemetry and the verdict of one execution (MuJoCo or a MAVLink vehicle)."""

    SCHEMA = "2"

    target: str
    """sim | mavlink://HOST:PORT."""
    success: bool
    """Placement success (DESIGN.md section 7)."""
    reason: str
    """ok | collision:<geom> | dropped | off_target:<cm> | unstable | controller_diverged."""
    t: np.ndarray
    """(K,) float64 seconds since start."""
    base_pose: np.ndarray
    """(K, 7) float64 base position (m) and quaternion wxyz, world frame."""
    joints: np.ndarray
    """(K, J) float64 arm joint angles, radians."""
    ee_pose: np.ndarray
    """(K, 7) float64 end-effector position and quaternion wxyz, world frame."""
    obj_pose: np.ndarray
    """(K, 7) float64 object position and quaternion wxyz, world frame."""
    ee_error_rms_m: float
    """RMS end-effector tracking error, metres."""
    ee_error_max_m: float
    """Largest end-effector tracking error, metres."""
    release_error_m: float
    """Distance of the released object's centroid from the goal, metres."""
    mcap_path: str
    """Flight record (MCAP), relative to the run folder (``execute/flight.mcap``); empty if none.
    The bytes travel in ``mcap``; ``files()`` names them for the store to write beside the artifact."""
    ee_target: np.ndarray = None
    """(K, 7) float64 commanded end-effector position and quaternion wxyz, world frame."""
    thrust_cmd: np.ndarray = None
    """(K, 4) float64 commanded rotor thrusts, newtons (rotor order of ``tasks.sim.am_model.ROTORS``)."""
    joint_cmd: np.ndarray = None
    """(K, J) float64 arm joint commands from the IK, radians."""
    gripper_opening: np.ndarray = None
    """(K,) float64 distance between the finger pads, metres."""
    phase: np.ndarray = None
    """(K,) int8 flight phase: 0 settle, 1 track, 2 hold, 3 release (opening), 4 retreat."""
    contact_t: np.ndarray = None
    """(C,) float64 start time of each contact of the AM or the object with the scene, seconds."""
    contact_pairs: list[str] = None
    """(C,) ``"<AM or object geom>|<scene geom>"`` for each ``contact_t``."""
    final_contacts: list[str] = None
    """Scene geoms the object touches at the end (its support)."""
    t_release: float = float("nan")
    """Time the gripper was opened, seconds since start; NaN if never."""
    diverged: bool = False
    """Whether the flight was aborted (tilt, tracking error or non-finite state)."""
    max_slip_m: float = 0.0
    """Largest displacement of the object in the EE frame before the release, metres."""
    obj_speed_final_mps: float = float("nan")
    """Object speed at the end (``after_release_s`` after the release), m/s."""
    obj_tilt_final_deg: float = float("nan")
    """Tilt of the object's up axis from the goal's at the end, degrees."""
    sim_time_s: float = 0.0
    """Simulated duration, seconds."""
    mcap: np.ndarray = None
    """(M,) uint8 bytes of the MCAP flight record (empty when none)."""
    video: np.ndarray = None
    """(V,) uint8 bytes of the chase-camera MP4 (empty when none)."""
    keyframes: np.ndarray = None
    """(F, H, W, 3) uint8 RGB chase-camera frames at the start, the release and the end (F may be 0)."""

    def files(self) -> dict[str, bytes]:
        """Side files for the stage folder: ``flight.mcap`` and ``flight.mp4`` (when recorded)."""
        out = {}
        if self.mcap is not None and len(self.mcap):
            out["flight.mcap"] = np.asarray(self.mcap, dtype=np.uint8).tobytes()
        if self.video is not None and len(self.video):
            out["flight.mp4"] = np.asarray(self.video, dtype=np.uint8).tobytes()
        return out

    def previews(self) -> dict[str, np.ndarray]:
        """The chase camera at the start, the release and the end, captioned with the time and the verdict;
        and the end effector's commanded and flown paths with the object's, front and top."""
        from artifacts import previews as pv

        names = ("start", "release", "end")
        kf = self.keyframes if self.keyframes is not None else np.zeros((0, 1, 1, 3), np.uint8)
        verdict = f"{'success' if self.success else 'FAILED'}: {self.reason}"
        times = [float(self.t[0]) if len(self.t) else 0.0, self.t_release, float(self.t[-1]) if len(self.t) else 0.0]
        out = {}
        for i in range(len(kf)):
            name = names[i] if i < 3 else str(i)
            when = f" at {times[i]:.1f} s" if i < 3 and np.isfinite(times[i]) else ""
            out[f"chase_{name}"] = pv.stack_v(kf[i], pv.caption(kf[i].shape[1], f"{name}{when}; {verdict}"))
        if self.ee_target is not None and len(self.ee_target) and len(self.ee_pose):
            views = pv.path_views(np.zeros((0, 3)), [(self.ee_target[:, :3], pv.BLUE, "EE commanded"),
                                                     (self.ee_pose[:, :3], pv.RED, "EE flown"),
                                                     (self.obj_pose[:, :3], pv.ORANGE, "object")])
            out["trajectory"] = pv.stack_v(views, pv.caption(views.shape[1], (
                f"{verdict}; EE error rms {100 * self.ee_error_rms_m:.1f} cm, max {100 * self.ee_error_max_m:.1f} cm;"
                f" release error {100 * self.release_error_m:.1f} cm")))
        return out
