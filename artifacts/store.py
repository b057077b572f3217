"""Artifact storage: ``runs/<run_id>/<stage>/{artifact.json, arrays.npz, preview_*.png}``.

Every write goes to a temporary sibling folder that is renamed into place when complete, so a
reader never sees half an artifact. Each artifact carries a content hash (see ``record.py``).
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from artifacts.record import arrays_from_npz, content_hash, from_record, npz_bytes, to_record

__all__ = ["ArtifactRef", "RunStore", "save_artifact", "load_artifact", "artifact_hash", "atomic_write_bytes",
           "atomic_write_json", "ARTIFACT_TYPES", "register_artifact"]

ARTIFACT_TYPES: dict[str, type] = {}


def register_artifact(cls: type) -> type:
    """Class decorator: make an artifact type loadable by name (``cls.SCHEMA`` is its version)."""
    ARTIFACT_TYPES[cls.__name__] = cls
    return cls


@dataclass(frozen=True)
class ArtifactRef:
    """A small, JSON-serialisable pointer to a stored artifact: what Prefect persists."""

    stage: str
    """Stage that produced the artifact."""
    type: str
    """Artifact class name."""
    path: str
    """Absolute path of the artifact folder."""
    hash: str
    """sha256 content hash (hex)."""

    def to_json(self) -> dict[str, str]:
        return {"stage": self.stage, "type": self.type, "path": self.path, "hash": self.hash}

    @staticmethod
    def from_json(d: dict[str, str]) -> ArtifactRef:
        return ArtifactRef(stage=d["stage"], type=d["type"], path=d["path"], hash=d["hash"])


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_json(path: Path, obj: Any, sort_keys: bool = False) -> None:
    """Atomically write ``obj`` as indented JSON."""
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=sort_keys, allow_nan=True) + "\n").encode())


def artifact_hash(artifact: Any) -> str:
    """Content hash of an artifact instance."""
    arrays, fields = to_record(artifact)
    return content_hash(type(artifact).__name__, artifact.SCHEMA, arrays, fields)


def _png_bytes(img: np.ndarray) -> bytes:
    import cv2

    img = np.asarray(img)
    if img.ndim == 3 and img.shape[2] == 3:
        img = img[..., ::-1]  # artifacts hold RGB, OpenCV writes BGR
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(img))
    if not ok:
        raise ValueError("could not encode preview PNG")
    return buf.tobytes()


def save_artifact(artifact: Any, folder: Path, stage: str, previews: bool = True) -> ArtifactRef:
    """Store ``artifact`` in ``folder`` (replaced as a whole, atomically); return its reference."""
    folder = Path(folder).resolve()
    arrays, fields = to_record(artifact)
    type_name = type(artifact).__name__
    digest = content_hash(type_name, artifact.SCHEMA, arrays, fields)
    meta = {"type": type_name, "schema": artifact.SCHEMA, "stage": stage, "hash": digest, "fields": fields}
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = folder.parent / f".{folder.name}.tmp-{uuid.uuid4().hex[:8]}"
    tmp.mkdir()
    try:
        (tmp / "arrays.npz").write_bytes(npz_bytes(arrays))
        if previews and hasattr(artifact, "previews"):
            for name, img in artifact.previews().items():
                (tmp / f"preview_{name}.png").write_bytes(_png_bytes(img))
        if hasattr(artifact, "files"):  # side files an artifact carries (a flight's MCAP, its video)
            for name, data in artifact.files().items():
                (tmp / name).write_bytes(data)
        # artifact.json last: its presence marks a complete artifact.
        (tmp / "artifact.json").write_text(json.dumps(meta, indent=1, sort_keys=True, allow_nan=True) + "\n")
        old = None
        if folder.exists():
            old = folder.parent / f".{folder.name}.old-{uuid.uuid4().hex[:8]}"
            os.replace(folder, old)
        os.replace(tmp, folder)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return ArtifactRef(stage=stage, type=type_name, path=str(folder), hash=digest)


def load_artifact(folder: Path, verify: bool = True) -> Any:
    """Load the artifact stored in ``folder``; with ``verify`` its content hash is re-checked."""
    folder = Path(folder)
    meta_path = folder / "artifact.json"
    if not meta_path.is_file():
        raise FileNotFoundError(f"{meta_path}: no artifact stored here")
    meta = json.loads(meta_path.read_text())
    cls = ARTIFACT_TYPES.get(meta["type"])
    if cls is None:
        raise ValueError(f"{meta_path}: unknown artifact type '{meta['type']}'")
    if meta["schema"] != cls.SCHEMA:
        raise ValueError(f"{meta_path}: schema {meta['schema']} but this code reads {cls.SCHEMA}")
    arrays = arrays_from_npz(str(folder / "arrays.npz"))
    if verify:
        digest = content_hash(meta["type"], meta["schema"], arrays, meta["fields"])
        if digest != meta["hash"]:
            raise ValueError(f"{folder}: content hash mismatch (stored {meta['hash'][:12]}, got {digest[:12]})")
    return from_record(cls, arrays, meta["fields"])


def stored_hash(folder: Path) -> str | None:
    """The hash recorded in ``folder/artifact.json``, or None when there is no complete artifact."""
    try:
        return json.loads((Path(folder) / "artifact.json").read_text())["hash"]
    except (OSError, ValueError, KeyError):
        return None


class RunStore:
    """The folder of one run: ``<runs_root>/<run_id>/<stage>/`` plus ``result.json``."""

    def __init__(self, run_dir: Path):
        self.run_dir = Path(run_dir).resolve()

    @classmethod
    def create(cls, runs_root: Path, run_id: str) -> RunStore:
        return cls(Path(runs_root) / run_id)

    def stage_dir(self, stage: str) -> Path:
        return self.run_dir / stage

    def save(self, stage: str, artifact: Any) -> ArtifactRef:
        return save_artifact(artifact, self.stage_dir(stage), stage)

    def load(self, stage: str, verify: bool = True) -> Any:
        return load_artifact(self.stage_dir(stage), verify=verify)

    def ref(self, stage: str) -> ArtifactRef | None:
        """Reference to the stored artifact of ``stage``, or None if there is none."""
        folder = self.stage_dir(stage)
        digest = stored_hash(folder)
        if digest is None:
            return None
        meta = json.loads((folder / "artifact.json").read_text())
        return ArtifactRef(stage=stage, type=meta["type"], path=str(folder), hash=digest)

    def adopt(self, ref: ArtifactRef) -> ArtifactRef:
        """Make ``ref``'s artifact (maybe stored in another run) present in this run; return the local ref."""
        local = self.stage_dir(ref.stage)
        if Path(ref.path).resolve() == local and stored_hash(local) == ref.hash:
            return ref
        if stored_hash(local) == ref.hash:
            return ArtifactRef(ref.stage, ref.type, str(local), ref.hash)
        src = Path(ref.path)
        if stored_hash(src) != ref.hash:
            raise FileNotFoundError(f"cached artifact {src} is missing or changed")
        tmp = local.parent / f".{local.name}.tmp-{uuid.uuid4().hex[:8]}"
        shutil.copytree(src, tmp)
        if local.exists():
            shutil.rmtree(local)
        os.replace(tmp, local)
        return ArtifactRef(ref.stage, ref.type, str(local), ref.hash)

    def write_result(self, result: dict) -> None:
        atomic_write_json(self.run_dir / "result.json", result)

    def read_result(self) -> dict | None:
        p = self.run_dir / "result.json"
        return json.loads(p.read_text()) if p.is_file() else None
