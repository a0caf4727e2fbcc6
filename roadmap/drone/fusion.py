"""Altitude from an IMU and an altimeter: a three-state Kalman filter.

Neither sensor is enough on its own. A barometric or time-of-flight altimeter is unbiased but
noisy (tens of centimetres); integrating the IMU's vertical acceleration is smooth but drifts
quadratically with any accelerometer bias. The filter predicts with the IMU at its high rate
and corrects with the altimeter whenever a reading arrives, estimating the accelerometer bias
as a third state so that the drift cancels.

State: altitude z (m), vertical velocity (m/s), accelerometer bias (m/s^2). The IMU gives the
specific force along the world's up axis (what an accelerometer reads: +9.81 m/s^2 at rest),
which for a body that only yaws is its own z axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GRAVITY_MPS2 = 9.81


@dataclass(frozen=True)
class FusionConfig:
    """Noise model of the two sensors; the filter's only tuning."""

    accel_noise_mps2: float = 0.1
    """Standard deviation of one accelerometer sample (m/s^2)."""
    bias_walk_mps2: float = 0.01
    """How fast the accelerometer bias may wander (m/s^2 per sqrt(s))."""
    altimeter_noise_m: float = 0.3
    """Standard deviation of one altimeter reading (m)."""
    initial_altitude_m: float = 0.0
    initial_altitude_std_m: float = 1.0
    initial_bias_std_mps2: float = 0.5


class AltitudeFilter:
    """Kalman filter over (altitude, vertical velocity, accelerometer bias)."""

    def __init__(self, config: FusionConfig = FusionConfig()) -> None:
        self.config = config
        self.state = np.array([config.initial_altitude_m, 0.0, 0.0])
        self.covariance = np.diag(
            [config.initial_altitude_std_m**2, 0.1**2, config.initial_bias_std_mps2**2]
        )

    @property
    def altitude_m(self) -> float:
        return float(self.state[0])

    @property
    def vertical_velocity_mps(self) -> float:
        return float(self.state[1])

    @property
    def accel_bias_mps2(self) -> float:
        return float(self.state[2])

    def predict(self, specific_force_z_mps2: float, dt_s: float) -> None:
        """Advance by ``dt_s`` seconds with one accelerometer reading (gravity included)."""
        if not dt_s > 0:
            raise ValueError(f"dt_s must be > 0, got {dt_s!r}")
        acceleration = specific_force_z_mps2 - GRAVITY_MPS2
        transition = np.array([[1.0, dt_s, -0.5 * dt_s**2], [0.0, 1.0, -dt_s], [0.0, 0.0, 1.0]])
        control = np.array([0.5 * dt_s**2, dt_s, 0.0])
        self.state = transition @ self.state + control * acceleration
        noise_gain = np.array([0.5 * dt_s**2, dt_s, 0.0])
        process = np.outer(noise_gain, noise_gain) * self.config.accel_noise_mps2**2
        process[2, 2] = self.config.bias_walk_mps2**2 * dt_s
        self.covariance = transition @ self.covariance @ transition.T + process

    def update(self, altimeter_m: float) -> None:
        """Correct with one altimeter reading (m)."""
        innovation = altimeter_m - self.state[0]
        variance = self.covariance[0, 0] + self.config.altimeter_noise_m**2
        gain = self.covariance[:, 0] / variance
        self.state = self.state + gain * innovation
        self.covariance = self.covariance - np.outer(gain, self.covariance[0, :])
