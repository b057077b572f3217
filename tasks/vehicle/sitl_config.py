"""Config of ``aeroplace sitl`` (``SitlConfig``) and its battery model.

Battery model (documented because the flight's telemetry depends on it): a pack of ``cells`` LiPo
cells whose open-circuit voltage falls linearly from ``cell_full_v`` to ``cell_empty_v`` with the
charge drawn; the current is the rotors' electrical power over the pack voltage plus the avionics'
``idle_current_a``. Each rotor's power is the ideal induced power of momentum theory,
``P = f^1.5 / sqrt(2 rho A)`` (thrust ``f`` N, disc area ``A = pi r^2`` of the robot's rotor radius),
over ``efficiency`` (figure of merit times motor and ESC efficiency). The terminal voltage sags by
``current * internal_resistance_ohm``. For the 3.35 kg Tarot 650 AM in hover (8.2 N a rotor) that is
about 360 W, 24 A at 15 V: some 12 minutes from a 5000 mAh 4S pack, the right order for that frame.
"""

from __future__ import annotations

import math

from pydantic import Field

from tasks.config_io import Section
from tasks.sim.am_model import AMModelConfig
from tasks.sim.controllers import ControllerConfig
from tasks.sim.flight import FlightConfig, RealismConfig
from tasks.vehicle.link import LinkFaults
from tasks.vehicle.ned import LocalFrame

__all__ = ["BatteryConfig", "StreamRates", "SitlConfig", "Battery"]


class BatteryConfig(Section):
    cells: int = Field(4, ge=1)
    """LiPo cells in series."""
    capacity_mah: float = Field(5000.0, gt=0)
    """Pack capacity, mAh."""
    start_remaining: float = Field(1.0, gt=0, le=1)
    """Charge at the start, fraction of the capacity."""
    cell_full_v: float = Field(4.2, gt=0)
    """Open-circuit cell voltage when full, volts."""
    cell_empty_v: float = Field(3.5, gt=0)
    """Open-circuit cell voltage when empty, volts."""
    internal_resistance_ohm: float = Field(0.03, ge=0)
    """Pack internal resistance, ohms (voltage sag under load)."""
    efficiency: float = Field(0.5, gt=0, le=1)
    """Ideal induced power over electrical power (figure of merit times motor and ESC efficiency)."""
    idle_current_a: float = Field(0.5, ge=0)
    """Current of the avionics, servos and gripper, amperes."""
    air_density_kgm3: float = Field(1.225, gt=0)
    """Air density, kg/m^3."""


class StreamRates(Section):
    heartbeat_hz: float = Field(1.0, gt=0)
    """HEARTBEAT rate (sim time), Hz."""
    local_position_hz: float = Field(50.0, gt=0)
    """LOCAL_POSITION_NED rate, Hz."""
    attitude_quaternion_hz: float = Field(50.0, gt=0)
    """ATTITUDE_QUATERNION rate, Hz."""
    attitude_hz: float = Field(10.0, gt=0)
    """ATTITUDE (Euler angles, what ground stations draw) rate, Hz."""
    sys_status_hz: float = Field(2.0, gt=0)
    """SYS_STATUS (battery) rate, Hz."""
    battery_status_hz: float = Field(1.0, gt=0)
    """BATTERY_STATUS rate, Hz."""
    extended_sys_state_hz: float = Field(2.0, gt=0)
    """EXTENDED_SYS_STATE (landed state) rate, Hz."""


class SitlConfig(Section):
    speed_factor: float = Field(1.0, gt=0)
    """Sim time runs this many times faster than the wall clock (PX4_SIM_SPEED_FACTOR); when the machine
    cannot keep up the SITL runs flat out (the achieved factor is printed at exit)."""
    rates: StreamRates = StreamRates()
    """Telemetry stream rates, Hz of sim time."""
    offboard_loss_timeout_s: float = Field(1.0, gt=0)
    """PX4's COM_OF_LOSS_T: setpoints older than this (sim seconds) end OFFBOARD: the vehicle holds."""
    min_offboard_stream_s: float = Field(1.0, ge=0)
    """OFFBOARD is accepted only after setpoints have streamed this long (PX4 asks for a stream before
    the switch), sim seconds."""
    setpoint_extrapolate_s: float = Field(0.1, ge=0)
    """The latest setpoint moves on with its own velocity and acceleration for up to this long (sim
    seconds) from its time stamp (``time_boot_ms``, when that reads the vehicle's clock to 0.25 s; else
    from its arrival) until the next one comes, as ``fly_placement`` samples its reference at the control
    rate; 0: held as it came (a staircase at the client's rate)."""
    yaw_rate_from_setpoints: bool = False
    """Off, as in PX4 (a client that leaves out the yaw rate meets what it would meet on PX4). On: a
    setpoint whose yaw rate is ignored gets the rate of the yaw setpoints (their difference over their
    time stamps) as the turn's feed-forward, as ``fly_placement`` feeds its reference's yaw rate. Without it
    the controller's yaw integrator winds up in a turn and keeps the lag as a heading offset once it
    freezes at the set-down: a 1.5 rad turn left 0.15 rad and put the object 7.8 cm off (the stacking task
    of the small benchmark). Our client sends the yaw rate."""
    max_derived_yaw_rate_radps: float = Field(1.5, gt=0)
    """Bound on that derived yaw rate (a yaw step is flown at the controller's bounded rate), rad/s."""
    arm_ramp_max_s: float = Field(0.2, gt=0)
    """The arm servos ramp from one DO_SET_ACTUATOR command to the next over the interval between
    them, at most this long (the first command, or one after a pause), sim seconds."""
    stand_radius_m: float = Field(0.05, gt=0)
    """Within this distance of its start position the AM is on its stand: landed (ON_GROUND)."""
    land_speed_mps: float = Field(0.5, gt=0)
    """Descent rate of LAND (PX4's MPC_LAND_SPEED), m/s."""
    land_detect_s: float = Field(0.5, gt=0)
    """LAND: touching the scene this long, barely moving, is landed (then the vehicle disarms), seconds."""
    battery: BatteryConfig = BatteryConfig()
    """Battery model (module docstring)."""
    faults: LinkFaults = LinkFaults()
    """Link faults at the vehicle's end (loss, latency, cut) on the sim clock."""
    reject_command: int | None = None
    """A MAV_CMD id always answered DENIED (fault injection); None: none."""
    local_frame: LocalFrame = LocalFrame()
    """Where the vehicle's local NED frame sits in the world (must match the client's)."""
    model: AMModelConfig = AMModelConfig()
    """AM model; a run folder's own ``execute.model`` is used by ``aeroplace sitl``."""
    controller: ControllerConfig = ControllerConfig()
    """Base SE(3) controller gains, arm servo integrator gain."""
    realism: RealismConfig = RealismConfig()
    """Estimation noise, rotor noise, wind."""
    flight: FlightConfig = FlightConfig()
    """Control, arm and telemetry rates, release opening, divergence limits (the rest is unused here)."""


class Battery:
    """The pack's state of charge, integrated from the rotor thrusts (module docstring)."""

    def __init__(self, cfg: BatteryConfig, rotor_radius_m: float):
        self.cfg = cfg
        self.k = 1.0 / (math.sqrt(2.0 * cfg.air_density_kgm3 * math.pi * rotor_radius_m ** 2) * cfg.efficiency)
        self.used_mah = (1.0 - cfg.start_remaining) * cfg.capacity_mah
        self.current_a = cfg.idle_current_a
        self.voltage_v = self._open_circuit_v()

    @property
    def remaining(self) -> float:
        """Charge left, fraction of the capacity."""
        return max(0.0, 1.0 - self.used_mah / self.cfg.capacity_mah)

    def _open_circuit_v(self) -> float:
        c = self.cfg
        return c.cells * (c.cell_empty_v + self.remaining * (c.cell_full_v - c.cell_empty_v))

    def update(self, thrusts_n, dt: float) -> None:
        """Draw the current of rotor thrusts ``thrusts_n`` (4,) N for ``dt`` seconds."""
        power_w = self.k * sum(max(float(f), 0.0) ** 1.5 for f in thrusts_n)
        v_oc = self._open_circuit_v()
        self.current_a = self.cfg.idle_current_a + power_w / max(v_oc, 1e-3)
        self.voltage_v = max(0.0, v_oc - self.current_a * self.cfg.internal_resistance_ohm)
        self.used_mah += self.current_a * dt / 3.6
