"""MuJoCo worlds: benchmark objects and scenes, and (later) the aerial manipulator."""
