"""What every local model backend shares: a missing torch or transformers says what to install, and the
shipped override files that pick a local backend validate. The backends themselves: test_local_depth.py
(Depth Anything), test_local_sam.py (SAM) and test_local_diffusers.py (the diffusers editors); their tiny
models: local_models_support.py."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from local_models_support import H, W, _rgb

from tasks.config import EstimateDepthConfig, SegmentConfig
from tasks.errors import SegmentationFailed


def test_missing_torch_or_transformers_says_what_to_install(monkeypatch, tmp_path):
    from tasks.estimate_depth import DepthEstimationFailed
    from tasks.models.depth import estimate_depth_anything
    from tasks.models.masks import sam_mask

    monkeypatch.setitem(sys.modules, "transformers", None)  # import transformers -> ImportError
    with pytest.raises(DepthEstimationFailed, match=r'transformers is not installed\): pip install -e "\.\[models\]"'):
        estimate_depth_anything(_rgb(), EstimateDepthConfig(weights=str(tmp_path)))
    with pytest.raises(SegmentationFailed, match=r'pip install -e "\.\[models\]"'):
        sam_mask(_rgb(), np.ones((H, W), bool), SegmentConfig(sam_weights=str(tmp_path)))


@pytest.mark.parametrize("name, section, backend", [("depth/depth_anything.yaml", "estimate_depth", "depth_anything"),
                                                    ("depth/depth_anything_metric.yaml", "estimate_depth",
                                                     "depth_anything"),
                                                    ("segment/sam.yaml", "segment", "sam")])
def test_the_shipped_override_files_validate_and_name_their_backend(name, section, backend):
    from tasks.config import CONFIG_DIR, load_config

    cfg = load_config(CONFIG_DIR / name)
    assert getattr(cfg, section).backend == backend
