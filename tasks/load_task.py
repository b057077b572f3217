"""``load_task``: read and validate a task folder (DESIGN.md section 5) into ``TaskInputs``.

Every check a user's capture can fail raises ``TaskFormatError`` with one line naming the file and
the field. ``ground_truth`` and ``sim/record.json`` are never read here (scorers only).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from artifacts.geometry import is_rigid
from artifacts.inputs import CameraView, GripperState, SimCandidate, TaskInputs
from tasks.config import LoadTaskConfig
from tasks.errors import ConfigError, TaskFormatError
from tasks.robot import load_robot, robot_config_path

__all__ = ["load_task", "task_folder_hash", "TASK_FILE", "DEPTH_KINDS"]

TASK_FILE = "task.yaml"
DEPTH_KINDS = ("relative_inverse", "relative", "metric")
_SCORER_ONLY_KEYS = ("ground_truth",)


class _Ctx:
    """Where we are in the task folder, for error messages."""

    def __init__(self, root: Path):
        self.root = root
        self.yaml = root / TASK_FILE

    def fail(self, field: str, msg: str, file: Path | None = None) -> TaskFormatError:
        where = file if file is not None else self.yaml
        return TaskFormatError(f"{where}: field '{field}': {msg}")


def _read_spec(root: Path) -> dict:
    import yaml

    from tasks.config_io import safe_load

    path = root / TASK_FILE
    if not root.is_dir():
        raise TaskFormatError(f"{root}: not a task folder (no such directory)")
    if not path.is_file():
        raise TaskFormatError(f"{path}: missing (a task folder needs {TASK_FILE})")
    try:
        spec = safe_load(path.read_text())
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        raise TaskFormatError(f"{path}: invalid YAML{f' at line {mark.line + 1}' if mark else ''}") from None
    if not isinstance(spec, dict):
        raise TaskFormatError(f"{path}: expected a mapping at the top level")
    return spec


def _get(ctx: _Ctx, spec: dict, dotted: str, required: bool = True) -> Any:
    node: Any = spec
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            if required:
                raise ctx.fail(dotted, "missing")
            return None
        node = node[part]
    return node


def _file(ctx: _Ctx, spec: dict, dotted: str, required: bool = True) -> Path | None:
    name = _get(ctx, spec, dotted, required)
    if name is None:
        return None
    if not isinstance(name, str) or not name:
        raise ctx.fail(dotted, f"expected a file name, got {name!r}")
    path = (ctx.root / name).resolve()
    if not path.is_file():
        raise ctx.fail(dotted, f"file {name} not found")
    return path


def _matrix(ctx: _Ctx, value: Any, field: str, shape: tuple[int, ...]) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ctx.fail(field, f"expected a numeric {shape[0]}x{shape[1]} matrix") from None
    if arr.shape != shape:
        raise ctx.fail(field, f"expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ctx.fail(field, "contains NaN or inf")
    return arr


def _transform(ctx: _Ctx, spec: dict, field: str) -> np.ndarray:
    T = _matrix(ctx, _get(ctx, spec, field), field, (4, 4))
    why = is_rigid(T)
    if why is not None:
        raise ctx.fail(field, f"not a rigid transform: {why}")
    return T


def _read_rgb(ctx: _Ctx, path: Path, field: str) -> np.ndarray:
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ctx.fail(field, "unreadable image", path)
    if img.ndim == 2 or (img.ndim == 3 and img.shape[2] == 1):
        raise ctx.fail(field, "grayscale image; an RGB colour image is needed", path)
    if img.ndim != 3 or img.shape[2] not in (3, 4):
        raise ctx.fail(field, f"unsupported image with shape {img.shape}", path)
    if img.dtype == np.uint16:
        img = (img // 257).astype(np.uint8)
    elif img.dtype != np.uint8:
        raise ctx.fail(field, f"unsupported pixel type {img.dtype}", path)
    rgb = img[..., 2::-1] if img.shape[2] == 4 else img[..., ::-1]  # BGR(A) -> RGB, alpha dropped
    return np.ascontiguousarray(rgb)


def _read_depth(ctx: _Ctx, path: Path, field: str, depth_scale: float | None, cfg: LoadTaskConfig,
                relative: bool = False) -> np.ndarray:
    import cv2

    if path.suffix.lower() == ".npy":
        try:
            raw = np.load(path, allow_pickle=False)
        except (ValueError, OSError):
            raise ctx.fail(field, "unreadable .npy depth", path) from None
        if raw.ndim != 2 or not np.issubdtype(raw.dtype, np.floating):
            raise ctx.fail(field, f".npy depth must be a 2-D float array in metres, got {raw.dtype} {raw.shape}", path)
        depth = raw.astype(np.float32)
    else:
        raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if raw is None:
            raise ctx.fail(field, "unreadable depth image", path)
        if raw.ndim != 2:
            raise ctx.fail(field, f"depth image must have one channel, got shape {raw.shape}", path)
        if raw.dtype != np.uint16:
            raise ctx.fail(field, f"depth PNG must be 16-bit, got {raw.dtype}", path)
        if depth_scale is None:
            raise ctx.fail("depth_scale", "missing (needed for 16-bit PNG depth: metres per unit)")
        depth = raw.astype(np.float32) * np.float32(depth_scale)
    finite = np.isfinite(depth)
    if relative:  # known only up to scale and shift (DESIGN.md section 4): any finite value, negative ones too
        if not finite.all():
            raise ctx.fail(field, f"{int((~finite).sum())} non-finite values (NaN or inf): a relative depth "
                                  "must be finite everywhere", path)
        return depth
    if np.any(depth[finite] < 0):
        raise ctx.fail(field, f"negative depth values (min {depth[finite].min():.3f} m)", path)
    valid = finite & (depth > 0)
    if not valid.any():
        raise ctx.fail(field, "depth is all zero or NaN", path)
    if valid.mean() < cfg.min_valid_depth_fraction:
        raise ctx.fail(field, f"only {100 * valid.mean():.1f}% of depth pixels are valid", path)
    med = float(np.median(depth[valid]))
    if med > cfg.max_depth_m:
        hint = "depth_scale" if path.suffix.lower() != ".npy" else field
        raise ctx.fail(hint, f"median depth {med:.1f} m exceeds {cfg.max_depth_m} m: wrong depth_scale or units?")
    return np.where(valid, depth, np.float32(0)).astype(np.float32)


def _intrinsics(ctx: _Ctx, spec: dict) -> tuple[np.ndarray, int | None, int | None]:
    value = _get(ctx, spec, "K")
    if isinstance(value, str):
        path = _file(ctx, spec, "K")
        try:
            data = json.loads(path.read_text())
            flat = np.asarray(data["intrinsic_matrix"], dtype=np.float64)
        except (ValueError, KeyError, TypeError):
            raise ctx.fail("intrinsic_matrix", "Open3D intrinsics JSON needs 9 numbers in 'intrinsic_matrix'",
                           path) from None
        if flat.shape != (9,):
            raise ctx.fail("intrinsic_matrix", f"expected 9 numbers, got shape {flat.shape}", path)
        K = flat.reshape(3, 3).T  # Open3D stores the matrix column-major
        return K, data.get("width"), data.get("height")
    return _matrix(ctx, value, "K", (3, 3)), None, None


def _check_K(ctx: _Ctx, K: np.ndarray, width: int, height: int, cfg: LoadTaskConfig) -> None:
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ctx.fail("K", f"focal lengths must be positive, got fx={K[0, 0]}, fy={K[1, 1]}")
    if not np.allclose(K[2], [0, 0, 1]) or abs(K[1, 0]) > 1e-9 or abs(K[2, 0]) > 1e-9:
        raise ctx.fail("K", f"not a pinhole matrix (rows {K.tolist()})")
    m = cfg.principal_point_margin
    if not (abs(K[0, 2] - width / 2) <= m * width and abs(K[1, 2] - height / 2) <= m * height):
        raise ctx.fail("K", f"principal point ({K[0, 2]:.1f}, {K[1, 2]:.1f}) does not fit a {width}x{height} image")


def _view(ctx: _Ctx, spec: dict, name: str, size: tuple[int, int], scale: float | None,
          cfg: LoadTaskConfig) -> CameraView:
    rgb_path = _file(ctx, spec, f"{name}.rgb")
    depth_path = _file(ctx, spec, f"{name}.depth")
    rgb = _read_rgb(ctx, rgb_path, f"{name}.rgb")
    depth = _read_depth(ctx, depth_path, f"{name}.depth", scale, cfg)
    if rgb.shape[:2] != depth.shape:
        raise ctx.fail(f"{name}.depth", f"size {depth.shape[1]}x{depth.shape[0]} != rgb size "
                                        f"{rgb.shape[1]}x{rgb.shape[0]}", depth_path)
    w, h = size
    if rgb.shape[:2] != (h, w):
        raise ctx.fail(f"{name}.rgb", f"size {rgb.shape[1]}x{rgb.shape[0]} != width x height {w}x{h}", rgb_path)
    mask = None
    mask_path = _file(ctx, spec, f"{name}.mask", required=False)
    if mask_path is not None:
        import cv2

        m = cv2.imread(str(mask_path), cv2.IMREAD_GRAYSCALE)
        if m is None:
            raise ctx.fail(f"{name}.mask", "unreadable mask image", mask_path)
        if m.shape != (h, w):
            raise ctx.fail(f"{name}.mask", f"size {m.shape[1]}x{m.shape[0]} != image size {w}x{h}", mask_path)
        mask = m > 127
        if not mask.any():
            raise ctx.fail(f"{name}.mask", "mask is empty", mask_path)
    return CameraView(rgb=rgb, depth=depth, T_world_cam=_transform(ctx, spec, f"{name}.T_world_cam"), mask=mask)


def _gripper(ctx: _Ctx, spec: dict, robot_name: str) -> GripperState:
    robot = load_robot(robot_name)
    q = np.asarray(_get(ctx, spec, "gripper.joint_angles"), dtype=np.float64).reshape(-1)
    if q.shape[0] != len(robot.arm.joints) or not np.all(np.isfinite(q)):
        raise ctx.fail("gripper.joint_angles", f"expected {len(robot.arm.joints)} finite angles for robot "
                                               f"'{robot_name}', got {q.tolist()}")
    for qi, j in zip(q, robot.arm.joints):
        lo, hi = j.limits_rad
        if not lo - 1e-6 <= qi <= hi + 1e-6:
            raise ctx.fail("gripper.joint_angles", f"{j.name} = {qi:.3f} rad is outside its limits [{lo}, {hi}]")
    return GripperState(T_world_base=_transform(ctx, spec, "gripper.T_world_base"), joint_angles=q,
                        T_world_ee_grasp=_transform(ctx, spec, "gripper.T_world_ee_grasp"))


def _sim_candidates(ctx: _Ctx) -> list[SimCandidate]:
    index = ctx.root / "sim" / "candidates.json"
    if not index.is_file():
        return []
    sim_ctx = _Ctx(ctx.root / "sim")
    sim_ctx.yaml = index
    try:
        entries = json.loads(index.read_text())["candidates"]
    except (ValueError, KeyError):
        raise TaskFormatError(f"{index}: field 'candidates': missing or not JSON") from None
    out = []
    for i, e in enumerate(entries):
        img_path = sim_ctx.root / str(e.get("image", ""))
        depth_path = sim_ctx.root / str(e.get("depth", ""))
        for key, p in (("image", img_path), ("depth", depth_path)):
            if not p.is_file():
                raise sim_ctx.fail(f"candidates.{i}.{key}", f"file {p.name} not found")
        if e.get("depth_kind") not in DEPTH_KINDS:
            raise sim_ctx.fail(f"candidates.{i}.depth_kind", f"must be one of {DEPTH_KINDS}")
        img = _read_rgb(sim_ctx, img_path, f"candidates.{i}.image")
        depth = np.load(depth_path, allow_pickle=False).astype(np.float32)
        if depth.shape != img.shape[:2]:
            raise sim_ctx.fail(f"candidates.{i}.depth", f"shape {depth.shape} != image size {img.shape[:2]}")
        out.append(SimCandidate(image=img, depth_est=depth, depth_kind=e["depth_kind"]))
    return out


def load_task(task_dir: Path, cfg: LoadTaskConfig = LoadTaskConfig()) -> TaskInputs:
    """Validate the task folder ``task_dir`` and load it into a ``TaskInputs`` artifact."""
    root = Path(task_dir).resolve()
    spec = _read_spec(root)
    ctx = _Ctx(root)

    instruction = _get(ctx, spec, "instruction")
    if not isinstance(instruction, str) or not instruction.strip():
        raise ctx.fail("instruction", "empty instruction")
    robot_name = _get(ctx, spec, "robot")
    try:
        load_robot(str(robot_name))
    except ConfigError as e:
        raise ctx.fail("robot", str(e)) from None

    K, json_w, json_h = _intrinsics(ctx, spec)
    width = _get(ctx, spec, "width", required=json_w is None) or json_w
    height = _get(ctx, spec, "height", required=json_h is None) or json_h
    if not (isinstance(width, int) and isinstance(height, int) and width > 0 and height > 0):
        raise ctx.fail("width", f"width and height must be positive integers, got {width!r} x {height!r}")
    if (json_w is not None and json_w != width) or (json_h is not None and json_h != height):
        raise ctx.fail("width", f"{width}x{height} differs from the intrinsics file's {json_w}x{json_h}")
    _check_K(ctx, K, width, height, _cfg := cfg)

    scale = spec.get("depth_scale")
    if scale is not None and (not isinstance(scale, (int, float)) or isinstance(scale, bool) or scale <= 0):
        raise ctx.fail("depth_scale", f"must be a positive number of metres per unit, got {scale!r}")

    object_view = _view(ctx, spec, "object_view", (width, height), scale, _cfg)
    scene_view = _view(ctx, spec, "scene_view", (width, height), scale, _cfg)
    gripper = _gripper(ctx, spec, str(robot_name))

    goal_image = goal_depth = goal_kind = None
    gpath = _file(ctx, spec, "goal_image", required=False)
    if gpath is not None:
        goal_image = _read_rgb(ctx, gpath, "goal_image")
    dpath = _file(ctx, spec, "goal_depth", required=False)
    if dpath is not None:
        if goal_image is None:
            raise ctx.fail("goal_depth", "given without goal_image")
        goal_kind = spec.get("goal_depth_kind")
        if goal_kind not in DEPTH_KINDS:
            raise ctx.fail("goal_depth_kind", f"must be one of {', '.join(DEPTH_KINDS)}, got {goal_kind!r}")
        # A relative estimate is not metres: skip the metric plausibility checks, keep the file ones.
        rel_cfg = cfg if goal_kind == "metric" else cfg.model_copy(update={"max_depth_m": float("inf")})
        goal_depth = _read_depth(ctx, dpath, "goal_depth", scale, rel_cfg, relative=goal_kind != "metric")
        if goal_depth.shape != goal_image.shape[:2]:
            raise ctx.fail("goal_depth", f"shape {goal_depth.shape} != goal_image size {goal_image.shape[:2]}", dpath)

    goal_point = _goal_point(ctx, spec, cfg, width, height)

    return TaskInputs(
        task_id=str(spec.get("id") or root.name),
        instruction=instruction.strip(),
        object_name=str(_get(ctx, spec, "object")),
        scene_name=str(_get(ctx, spec, "scene")),
        K=K,
        width=width,
        height=height,
        object_view=object_view,
        scene_view=scene_view,
        gripper=gripper,
        robot=str(robot_name),
        robot_config_sha256=hashlib.sha256(robot_config_path(str(robot_name)).read_bytes()).hexdigest(),
        goal_image=goal_image,
        goal_depth=goal_depth,
        goal_depth_kind=goal_kind,
        sim_candidates=_sim_candidates(ctx),
        goal_point=goal_point,
    )


def _goal_point(ctx: _Ctx, spec: dict, cfg: LoadTaskConfig, width: int, height: int) -> np.ndarray | None:
    """(2,) float64 pixel (u, v) inside the scene image: ``cfg.goal_point`` if set, else task.yaml's
    ``goal_point``; None when neither is given."""
    value = cfg.goal_point if cfg.goal_point is not None else spec.get("goal_point")
    if value is None:
        return None
    ok = (isinstance(value, (list, tuple)) and len(value) == 2
          and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value))
    if not ok:
        raise ctx.fail("goal_point", f"must be a pixel [u, v] of the scene image, got {value!r}")
    u, v = float(value[0]), float(value[1])
    if not (0 <= u <= width - 1 and 0 <= v <= height - 1):
        raise ctx.fail("goal_point", f"({u:g}, {v:g}) lies outside the {width}x{height} scene image")
    return np.array([u, v], np.float64)


def task_folder_hash(task_dir: Path) -> str:
    """sha256 of what ``load_task`` reads: task.yaml without scorer-only keys, plus every other file
    except ``sim/record.json``. Used as the cache key input of ``load_task``."""
    import yaml

    from tasks.config_io import safe_load

    root = Path(task_dir).resolve()
    h = hashlib.sha256()
    try:
        spec = safe_load((root / TASK_FILE).read_text())
    except (OSError, yaml.YAMLError):
        spec = None
    if isinstance(spec, dict):
        spec = {k: v for k, v in spec.items() if k not in _SCORER_ONLY_KEYS}
        robot_file = robot_config_path(str(spec.get("robot")))
        if robot_file.is_file():  # the robot config is an input of load_task too
            h.update(robot_file.read_bytes())
    h.update(json.dumps(spec, sort_keys=True, default=str).encode())
    if root.is_dir():
        for p in sorted(root.rglob("*")):
            rel = p.relative_to(root).as_posix()
            if p.is_file() and rel not in (TASK_FILE, "sim/record.json"):
                h.update(f"\n{rel}\n".encode())
                h.update(p.read_bytes())
    return h.hexdigest()
