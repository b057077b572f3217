"""The method's stage names in order (DESIGN.md section 2), importable without importing the stages."""

STAGE_ORDER = ("load_task", "foresight", "register_goal", "segment", "estimate_depth", "align_depth",
               "lift_clouds", "footprint", "place_object", "seed_path", "refine_flow", "execute")
"""Every stage of the method in order; result.json lists them all (those that did not run as "not_run")."""
