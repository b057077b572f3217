"""PX4's dialect of MAVLink: custom flight modes in HEARTBEAT and MAV_CMD_DO_SET_MODE, and magic numbers.

PX4 packs its mode into HEARTBEAT.custom_mode: main mode in bits 16-23, sub mode in bits 24-31
(``px4_custom_mode.h``); ``MAV_CMD_DO_SET_MODE`` carries base mode, main mode and sub mode as
params 1-3. Names follow pymavlink's ``px4_map`` so that ground stations show the same words.
"""

from __future__ import annotations

__all__ = ["MAIN", "AUTO_SUB", "MODE_NAMES", "custom_mode", "mode_name", "mode_of_name", "BASE_MODE_CUSTOM",
           "BASE_MODE_ARMED", "FORCE_DISARM_MAGIC", "GRIPPER_RELEASE", "GRIPPER_GRAB"]

MAIN = {"MANUAL": 1, "ALTCTL": 2, "POSCTL": 3, "AUTO": 4, "ACRO": 5, "OFFBOARD": 6, "STABILIZED": 7}
"""PX4 custom main modes."""
AUTO_SUB = {"READY": 1, "TAKEOFF": 2, "LOITER": 3, "MISSION": 4, "RTL": 5, "LAND": 6}
"""PX4 sub modes of AUTO."""
MODE_NAMES = ("MANUAL", "ALTCTL", "POSCTL", "OFFBOARD", "STABILIZED", "ACRO", "LOITER", "MISSION", "RTL", "LAND",
              "TAKEOFF")
"""Mode names a user or ground station may ask for (pymavlink's names; LOITER is PX4's Hold)."""

BASE_MODE_CUSTOM = 1  # MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
BASE_MODE_ARMED = 128  # MAV_MODE_FLAG_SAFETY_ARMED
FORCE_DISARM_MAGIC = 21196  # MAV_CMD_COMPONENT_ARM_DISARM param2: disarm even in the air
GRIPPER_RELEASE, GRIPPER_GRAB = 0, 1  # MAV_CMD_DO_GRIPPER param2 (GRIPPER_ACTIONS)


def custom_mode(main: int, sub: int = 0) -> int:
    """HEARTBEAT.custom_mode of PX4 main mode ``main`` and sub mode ``sub``."""
    return (int(main) & 0xFF) << 16 | (int(sub) & 0xFF) << 24


def mode_of_name(name: str) -> tuple[int, int]:
    """(main, sub) of a mode name (``OFFBOARD``, ``LOITER``, ``LAND``, ...); ValueError if unknown."""
    name = name.upper()
    if name == "HOLD":
        name = "LOITER"
    if name in MAIN and name != "AUTO":
        return MAIN[name], 0
    if name in AUTO_SUB:
        return MAIN["AUTO"], AUTO_SUB[name]
    raise ValueError(f"unknown PX4 mode '{name}' (modes: {', '.join(MODE_NAMES)})")


def mode_name(custom: int) -> str:
    """Name of a PX4 HEARTBEAT.custom_mode (``AUTO.<n>`` / ``MAIN<n>`` for an unknown one)."""
    main, sub = (custom >> 16) & 0xFF, (custom >> 24) & 0xFF
    if main == MAIN["AUTO"]:
        return next((k for k, v in AUTO_SUB.items() if v == sub), f"AUTO.{sub}")
    return next((k for k, v in MAIN.items() if v == main), f"MAIN{main}")
