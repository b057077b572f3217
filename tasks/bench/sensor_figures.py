"""Measured figures of the simulated depth sensor on generated benchmarks.

``python -m tasks.bench.sensor_figures DATASET_DIR [DATASET_DIR ...]`` prints, per dataset and view
(object_view = ``obj_depth.png``, scene_view = ``scene_depth.png``): the missing-pixel fraction (depth 0)
over frames (mean / median / p95), the sizes of the 8-connected missing patches (median, p90, in pixels,
and the share of missing pixels in patches of >= 50 px) and the mean per-cause fractions of
``sim/record.json`` (a pixel may count for several causes; ``flying`` counts mixed, not missing, pixels).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import cv2
import numpy as np

__all__ = ["dataset_figures", "main"]

VIEWS = {"object_view": "obj_depth.png", "scene_view": "scene_depth.png"}


def _patch_sizes(missing: np.ndarray) -> np.ndarray:
    """Pixel counts of the 8-connected components of a (H, W) bool mask."""
    n, _, stats, _ = cv2.connectedComponentsWithStats(missing.astype(np.uint8), connectivity=8)
    return stats[1:, cv2.CC_STAT_AREA]


def dataset_figures(root: Path) -> dict:
    """{view: {"missing": [per-frame fractions], "sizes": [patch sizes], "causes": {cause: [fractions]}}}."""
    root = Path(root)
    ids = [t["id"] for t in json.loads((root / "dataset.json").read_text())["tasks"]]
    out = {v: {"missing": [], "sizes": [], "causes": {}} for v in VIEWS}
    for tid in ids:
        rec = json.loads((root / tid / "sim" / "record.json").read_text()).get("sensor", {})
        for view, png in VIEWS.items():
            d = cv2.imread(str(root / tid / png), cv2.IMREAD_UNCHANGED)  # 16-bit units of depth_scale; 0 = none
            missing = d == 0
            out[view]["missing"].append(float(missing.mean()))
            out[view]["sizes"].extend(_patch_sizes(missing).tolist())
            for k, val in rec.get(view, {}).items():
                if k.endswith("_fraction"):
                    out[view]["causes"].setdefault(k[: -len("_fraction")], []).append(float(val))
    return out


def main(argv: list[str] | None = None) -> int:
    """Print the figures of each dataset folder given on the command line."""
    args = sys.argv[1:] if argv is None else argv
    if not args:
        print(__doc__.strip().splitlines()[2])
        return 2
    for root in args:
        print(f"{root}: {json.loads((Path(root) / 'dataset.json').read_text())['noise']}")
        for view, f in dataset_figures(Path(root)).items():
            m, s = np.asarray(f["missing"]), np.asarray(f["sizes"], float)
            big = s[s >= 50].sum() / max(s.sum(), 1)
            print(f"  {view:11s} missing mean {m.mean():.3f} median {np.median(m):.3f} p95 {np.percentile(m, 95):.3f}"
                  f" ({len(m)} frames) | patches {len(s)}: median {np.median(s) if len(s) else 0:.0f} px,"
                  f" p90 {np.percentile(s, 90) if len(s) else 0:.0f} px, {big:.0%} of missing px in >= 50 px")
            print("    causes (mean fraction of pixels): "
                  + ", ".join(f"{c} {np.mean(v):.3f}" for c, v in sorted(f["causes"].items())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
