"""A MuJoCo multirotor body: level flight, velocity loops, wind, a noisy IMU and altimeter.

Not a rotor model. The airframe is a box on x/y/z slide joints and a yaw hinge, so it stays
level (what a good attitude loop achieves); MuJoCo's velocity actuators stand in for the
velocity controller, gravity compensation for the hover thrust. What it does model is what the
action language and the state fusion need: body-frame velocity commands, first-order tracking
that depends on the (randomised) mass, bounded thrust, wind, and the two sensors' errors.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from roadmap.drone.actions import DroneAction, Twist6
from roadmap.drone.body import DroneConfig, DronePose, draw_domain


def drone_xml(config: DroneConfig, mass_kg: float) -> str:
    """The MJCF: a floor and a level box with three slide joints and a yaw hinge."""
    gain = 2 * math.pi * config.velocity_bandwidth_hz * config.mass_kg
    force = config.max_accel_mps2 * config.mass_kg
    yaw_gain = 2 * math.pi * config.yaw_bandwidth_hz * config.yaw_inertia_kgm2
    hx, hy, hz = config.half_size_m
    inertia = config.yaw_inertia_kgm2
    slides = "\n".join(
        f'      <joint name="{axis}" type="slide" axis="{vector}"/>'
        for axis, vector in (("x", "1 0 0"), ("y", "0 1 0"), ("z", "0 0 1"))
    )
    actuators = "\n".join(
        f'    <velocity name="{axis}" joint="{axis}" kv="{gain:.6g}" forcelimited="true"'
        f' forcerange="{-force:.6g} {force:.6g}"/>'
        for axis in ("x", "y", "z")
    )
    return f"""<mujoco model="roadmap_drone">
  <option timestep="{config.timestep_s:.6g}"/>
  <worldbody>
    <geom name="floor" type="plane" size="20 20 0.1"/>
    <body name="drone" gravcomp="1">
{slides}
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="{mass_kg:.6g}" diaginertia="{inertia} {inertia} {inertia}"/>
      <geom name="airframe" type="box" size="{hx:.6g} {hy:.6g} {hz:.6g}" mass="0"/>
      <site name="imu"/>
    </body>
  </worldbody>
  <actuator>
{actuators}
    <velocity name="yaw" joint="yaw" kv="{yaw_gain:.6g}"/>
  </actuator>
  <sensor>
    <accelerometer name="accelerometer" site="imu"/>
  </sensor>
</mujoco>
"""


class DroneSim:
    """One episode's drone, its physics and sensor errors drawn from ``seed``."""

    def __init__(self, seed: int, config: DroneConfig) -> None:
        self.config = config
        self._rng = np.random.default_rng(seed)
        self.domain = draw_domain(self._rng, config)
        self.model = mujoco.MjModel.from_xml_string(drone_xml(config, self.domain.mass_kg))
        self.data = mujoco.MjData(self.model)
        self.data.xfrc_applied[self.model.body("drone").id, :2] = self.domain.wind_n
        self.data.qpos[2] = config.start_altitude_m  # slide joints from the origin: qpos = pose
        mujoco.mj_forward(self.model, self.data)

    def step(self, twist: Twist6, duration_s: float) -> None:
        """Hold the body-frame ``twist`` for ``duration_s`` of sim time.

        Roll and pitch rates are ignored: the body is level by construction.
        """
        vx, vy, vz = twist.linear
        for _ in range(round(duration_s / self.config.timestep_s)):
            yaw = self.data.qpos[3]
            self.data.ctrl[:] = (
                vx * math.cos(yaw) - vy * math.sin(yaw),
                vx * math.sin(yaw) + vy * math.cos(yaw),
                vz,
                twist.angular[2],
            )
            mujoco.mj_step(self.model, self.data)

    def execute(self, action: DroneAction) -> None:
        """Fly ``action`` for its duration (``hover`` has none: it takes no time)."""
        self.step(action.twist(), action.duration_s)

    def pose(self) -> DronePose:
        x, y, z, yaw = self.data.qpos
        return DronePose(float(x), float(y), float(z), float(yaw))

    def velocity(self) -> Twist6:
        """Measured velocity: linear in the world frame (m/s), yaw rate (rad/s)."""
        vx, vy, vz, yaw_rate = self.data.qvel
        return Twist6((float(vx), float(vy), float(vz)), (0.0, 0.0, float(yaw_rate)))

    def specific_force_z(self) -> float:
        """Accelerometer z (m/s^2): true specific force plus this episode's bias and noise."""
        true = float(self.data.sensor("accelerometer").data[2])
        noise = self._rng.normal(0.0, self.domain.accel_noise_mps2)
        return true + self.domain.accel_bias_mps2 + noise

    def altimeter(self) -> float:
        """Altimeter reading (m): true height of the IMU above the floor plus noise."""
        return float(self.data.qpos[2]) + self._rng.normal(0.0, self.domain.altimeter_noise_m)
