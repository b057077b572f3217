"""Stage logic: pure functions ``stage(inputs..., cfg) -> Artifact``."""
