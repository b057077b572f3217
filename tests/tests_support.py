"""Constants shared by tests and fixtures."""

SMALL = {"seed": 0, "n_tasks": 4, "noise": "realistic", "width": 320, "height": 240}
"""The small benchmark of the session fixture ``small_bench``: one task per class, 320x240."""
