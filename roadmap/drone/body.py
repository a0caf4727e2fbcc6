"""What an aerial body is to the rest of the stack, and how each simulated one is randomised.

No mujoco here: :class:`AerialBody` is the interface a simulator or a real flight controller
bridge implements, and :func:`draw_domain` the domain-randomisation hook that draws one
episode's physics and sensor errors from a seed (``roadmap.drone.sim`` applies them).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from roadmap.drone.actions import Twist6


@dataclass(frozen=True)
class DronePose:
    """Position (m) in the world frame and yaw (rad, CCW positive); the body stays level."""

    x: float
    y: float
    z: float
    yaw: float


class AerialBody(Protocol):
    """A velocity-controlled multirotor with an IMU and an altimeter."""

    def step(self, twist: Twist6, duration_s: float) -> None:
        """Hold the body-frame ``twist`` for ``duration_s`` seconds."""
        ...

    def pose(self) -> DronePose: ...

    def specific_force_z(self) -> float:
        """One accelerometer reading along the body's up axis (m/s^2, +9.81 at rest)."""
        ...

    def altimeter(self) -> float:
        """One altimeter reading (m above the floor)."""
        ...


@dataclass(frozen=True)
class DomainRandomization:
    """Ranges (uniform) from which each episode's physics and sensor errors are drawn."""

    mass_scale: tuple[float, float] = (0.8, 1.2)
    """True mass over nominal; the velocity controller is tuned for the nominal mass."""
    wind_n: tuple[float, float] = (0.0, 0.5)
    """Magnitude (N) of a steady horizontal wind force, in a random direction."""
    accel_bias_mps2: tuple[float, float] = (-0.3, 0.3)
    accel_noise_mps2: tuple[float, float] = (0.05, 0.15)
    altimeter_noise_m: tuple[float, float] = (0.1, 0.4)


@dataclass(frozen=True)
class DroneDomain:
    """One episode's drawn values (see :class:`DomainRandomization`)."""

    mass_kg: float
    wind_n: tuple[float, float]
    """Wind force (N) along world x and y."""
    accel_bias_mps2: float
    accel_noise_mps2: float
    altimeter_noise_m: float


@dataclass(frozen=True)
class DroneConfig:
    """Nominal airframe and controller of the simulated drone."""

    timestep_s: float = 0.002
    """Physics timestep (s of sim time)."""
    mass_kg: float = 1.0
    """Nominal mass (kg), about a small indoor quadrotor with a camera and a Pi."""
    half_size_m: tuple[float, float, float] = (0.15, 0.15, 0.04)
    """Half extents (m) of the box standing in for the airframe and propellers."""
    velocity_bandwidth_hz: float = 3.0
    """Bandwidth of the linear velocity loop at nominal mass (1/time constant, /(2 pi) Hz)."""
    max_accel_mps2: float = 6.0
    """Largest acceleration (m/s^2) the motors can add at nominal mass, beyond hovering."""
    yaw_inertia_kgm2: float = 0.01
    yaw_bandwidth_hz: float = 3.0
    start_altitude_m: float = 1.0
    randomization: DomainRandomization = field(default_factory=DomainRandomization)


def draw_domain(rng: np.random.Generator, config: DroneConfig) -> DroneDomain:
    """The domain-randomisation hook: one episode's physics and sensor errors."""
    ranges = config.randomization
    wind = rng.uniform(*ranges.wind_n)
    heading = rng.uniform(-np.pi, np.pi)
    return DroneDomain(
        mass_kg=config.mass_kg * float(rng.uniform(*ranges.mass_scale)),
        wind_n=(float(wind * np.cos(heading)), float(wind * np.sin(heading))),
        accel_bias_mps2=float(rng.uniform(*ranges.accel_bias_mps2)),
        accel_noise_mps2=float(rng.uniform(*ranges.accel_noise_mps2)),
        altimeter_noise_m=float(rng.uniform(*ranges.altimeter_noise_m)),
    )
