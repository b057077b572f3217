"""The typed configuration's defaults and the shipped configs/pipeline.yaml agree."""


def test_the_code_defaults_are_the_shipped_configuration():
    """configs/pipeline.yaml is what `aeroplace run` and `sweep` use; a default changed in one place only would
    make the measured configuration and the documented one differ."""
    from tasks.config import PipelineConfig, load_config

    code, shipped = PipelineConfig().model_dump(), load_config().model_dump()
    assert code == shipped, {f"{s}.{k}": (v, shipped[s][k]) for s, sec in code.items() if isinstance(sec, dict)
                             for k, v in sec.items() if shipped[s].get(k) != v}


def test_every_shipped_partial_config_loads_over_the_defaults():
    """The files under configs/<stage>/ are what the README tells users to pass with --config."""
    from pathlib import Path

    from tasks.config import load_config

    root = Path(__file__).resolve().parents[2] / "configs"
    files = sorted(p for d in ("foresight", "depth", "segment", "execute") for p in (root / d).glob("*.yaml"))
    assert len(files) >= 8
    for p in files:
        load_config(p)  # raises ConfigError naming the file and field otherwise
    assert load_config(root / "execute" / "no_video.yaml").execute.flight.video == "none"
