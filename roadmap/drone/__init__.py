"""Phase 2, drones: a 3-D action language, IMU + altimeter fusion, a randomised aerial body.

- `actions`: ``ascend_0.5_2.0s``-style commands mapped to a body-frame 6-DoF twist, strict
  like the ground grammar (rejected, never clamped; a parse error means ``hover``).
- `fusion`: `AltitudeFilter`, a Kalman filter over altitude, climb rate and accelerometer bias.
- `body`: the `AerialBody` interface and the domain-randomisation hook `draw_domain`.
- `sim`: `DroneSim`, a MuJoCo body that implements `AerialBody` (imports mujoco).

Nothing here imports mujoco except `roadmap.drone.sim`.
"""

from roadmap.drone.actions import (
    DEFAULT_DRONE_LIMITS,
    DRONE_VERBS,
    HOVER,
    DroneAction,
    DroneLimits,
    Twist6,
    drone_action_language,
    format_drone_action,
    parse_drone_action,
)
from roadmap.drone.body import (
    AerialBody,
    DomainRandomization,
    DroneConfig,
    DroneDomain,
    DronePose,
    draw_domain,
)
from roadmap.drone.fusion import AltitudeFilter, FusionConfig

__all__ = [
    "DEFAULT_DRONE_LIMITS",
    "DRONE_VERBS",
    "HOVER",
    "AerialBody",
    "AltitudeFilter",
    "DomainRandomization",
    "DroneAction",
    "DroneConfig",
    "DroneDomain",
    "DroneLimits",
    "DronePose",
    "FusionConfig",
    "Twist6",
    "draw_domain",
    "drone_action_language",
    "format_drone_action",
    "parse_drone_action",
]
