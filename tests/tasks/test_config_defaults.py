"""The typed configuration's defaults and the shipped configs/pipeline.yaml agree."""


def test_the_code_defaults_are_the_shipped_configuration():
    """configs/pipeline.yaml is what `aeroplace run` and `sweep` use; a default changed in one place only would
    make the measured configuration and the documented one differ."""
    from tasks.config import PipelineConfig, load_config

    code, shipped = PipelineConfig().model_dump(), load_config().model_dump()
    assert code == shipped, {f"{s}.{k}": (v, shipped[s][k]) for s, sec in code.items() if isinstance(sec, dict)
                             for k, v in sec.items() if shipped[s].get(k) != v}
