"""Config of the MAVLink vehicle target (``vehicle:`` in ``configs/pipeline.yaml``): link, stream, safety."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from tasks.config_io import Section
from tasks.vehicle.ned import LocalFrame

__all__ = ["SafetyConfig", "VehicleConfig"]


class SafetyConfig(Section):
    geofence_min_m: tuple[float, float, float] = (-20.0, -20.0, 0.2)
    """Lower corner of the geofence box, world frame, metres: no base setpoint of the flow may leave it
    (the base's lowest height keeps the rotors off the floor)."""
    geofence_max_m: tuple[float, float, float] = (20.0, 20.0, 6.0)
    """Upper corner of the geofence box, world frame, metres."""
    max_speed_mps: float = Field(1.0, gt=0)
    """Largest base speed of the timed flow, m/s (the robot's EE limit is checked by refine_flow)."""
    max_accel_mps2: float = Field(2.0, gt=0)
    """Largest base acceleration of the timed flow, m/s^2."""
    max_yaw_rate_radps: float = Field(1.2, gt=0)
    """Largest base yaw rate of the timed flow, rad/s."""
    min_clearance_m: float = Field(0.0, ge=0)
    """Smallest clearance the flow's own check must report (refine_flow's ``min_clearance_m``), metres."""
    max_start_offset_m: float = Field(0.15, gt=0)
    """The vehicle's reported base position must lie this close to the flow's start base pose, metres."""
    min_battery_frac: float = Field(0.3, ge=0, le=1)
    """Battery remaining below this fraction refuses the flight (and aborts it in the air)."""
    max_tracking_error_m: float = Field(0.25, gt=0)
    """In flight, a base farther than this from its setpoint aborts, metres."""
    link_timeout_s: float = Field(0.5, gt=0)
    """In flight, no message at all from the vehicle for this long (wall seconds; it streams its position
    at 50 Hz) is link loss: abort. A lossy link does not trip it: at 20 % loss a 0.5 s silence has a
    chance of about 0.2^25."""
    heartbeat_timeout_s: float = Field(5.0, gt=0)
    """In flight, no vehicle HEARTBEAT (1 Hz) for this long (wall seconds) is link loss: abort. PX4's own
    onboard-link loss timeout (COM_OBC_LOSS_T) is 5 s; 2 s tripped on a link losing 20 % of its messages."""
    min_setpoint_hz: float = Field(20.0, gt=0)
    """In flight, fewer setpoints than this per second (vehicle clock, over ``rate_window_s``) aborts."""
    rate_window_s: float = Field(1.0, gt=0)
    """Window of the setpoint-rate check, seconds."""
    on_violation: Literal["hold", "land"] = "hold"
    """What an in-flight violation asks the vehicle for: PX4 Hold (AUTO.LOITER) or Land (AUTO.LAND)."""


class VehicleConfig(Section):
    local_frame: LocalFrame = LocalFrame()
    """Where the vehicle's local NED frame sits in the world frame."""
    system_id: int = Field(245, ge=1, le=255)
    """Our MAVLink system id (a companion computer / ground station id, not the vehicle's)."""
    component_id: int = Field(191, ge=1, le=255)
    """Our MAVLink component id (MAV_COMP_ID_ONBOARD_COMPUTER)."""
    heartbeat_hz: float = Field(1.0, gt=0)
    """Our HEARTBEAT rate, Hz."""
    connect_timeout_s: float = Field(10.0, gt=0)
    """Wall seconds to wait for the vehicle's HEARTBEAT (autopilot PX4) and a position estimate."""
    setpoint_hz: float = Field(30.0, gt=0)
    """SET_POSITION_TARGET_LOCAL_NED rate, Hz of the vehicle's clock."""
    arm_hz: float = Field(15.0, gt=0)
    """MAV_CMD_DO_SET_ACTUATOR rate for the arm joints during the flow, Hz of the vehicle's clock. 50 Hz (the
    MuJoCo executor's IK rate) left the ten seed-0 flights where 15 Hz did (object 0.84 vs 0.85 cm from
    the MuJoCo execution's, median) at three times the command traffic."""
    pre_offboard_s: float = Field(1.5, gt=1.0)
    """Setpoints stream this long before OFFBOARD is requested (PX4 needs more than 1 s), seconds."""
    command_timeout_s: float = Field(0.5, gt=0)
    """Wall seconds to wait for each COMMAND_ACK before sending the command again (the sequence holds
    still meanwhile: the release waits at the release pose). Vehicle seconds at 3x (0.17 s of wall time)
    ran out on a loaded machine with 20 % loss."""
    command_retries: int = Field(4, ge=0)
    """Resends of a command whose ACK did not come."""
    mode_confirm_s: float = Field(5.0, gt=0)
    """Wall seconds to wait for the vehicle's HEARTBEAT to show a requested mode or arming state (PX4 sends it
    at 1 Hz; the SITL on a loaded 2-core machine once took more than the former 2 s)."""
    speed_factor: float = Field(1.0, gt=0)
    """How much faster than the wall clock the vehicle's clock runs (1 for a real vehicle; the SITL's
    ``--speed-factor``); checked against the vehicle's own timestamps before take-off."""
    safety: SafetyConfig = SafetyConfig()
    """The safety gate, before and during the flight."""
