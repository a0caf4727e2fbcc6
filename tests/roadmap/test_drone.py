"""Phase 2: the 3-D action language, altitude fusion and the randomised MuJoCo drone."""

import math

import numpy as np
import pytest

from litevla.actions import ActionParseError
from litevla.runtime.constrained import TokenTrie
from roadmap.drone import (
    HOVER,
    AltitudeFilter,
    DroneAction,
    DroneConfig,
    DroneLimits,
    FusionConfig,
    drone_action_language,
    format_drone_action,
    parse_drone_action,
)
from roadmap.drone.sim import DroneSim

SMALL = DroneLimits(
    max_horizontal_mps=0.3, max_vertical_mps=0.2, max_yaw_radps=0.3, max_duration_s=2.0
)


def test_every_string_of_the_language_round_trips_and_nothing_else_parses() -> None:
    language = drone_action_language(SMALL)
    # 4 horizontal verbs x 30 speeds + 2 vertical x 20 + 2 yaw x 30, each x 20 durations
    assert len(language) == 1 + (4 * 30 + 2 * 20 + 2 * 30) * 20
    for text in language:
        assert format_drone_action(parse_drone_action(text, SMALL)) == text
    # one step past each limit, on the grammar's grid
    for text in ("forward_0.31_1.0s", "ascend_0.21_1.0s", "yaw_left_0.31_1.0s", "left_0.1_2.1s"):
        with pytest.raises(ActionParseError, match="exceeds the limit"):
            parse_drone_action(text, SMALL)
    # the answers are prefix-free, so constrained decoding can hold the language in a trie
    TokenTrie([[*text.encode(), 0] for text in language])


@pytest.mark.parametrize(
    "text",
    ["", "hover ", "Hover", "ascend_0.50_2.0s", "ascend_.5_2.0s", "ascend_0.5_2s", "up_0.5_2.0s",
     "ascend_0.5_2.0s!", "hover_0.1_1.0s", "ascend_0.0_1.0s", "stop", "yaw_left_-0.2_1.0s"],
)  # fmt: skip
def test_anything_else_is_rejected_so_it_cannot_move_the_drone(text: str) -> None:
    with pytest.raises(ActionParseError, match=r"invalid drone action"):
        parse_drone_action(text)


@pytest.mark.parametrize(
    ("text", "linear", "angular"),
    [
        ("forward_0.5_1.0s", (0.5, 0, 0), (0, 0, 0)),
        ("backward_0.5_1.0s", (-0.5, 0, 0), (0, 0, 0)),
        ("left_0.25_1.0s", (0, 0.25, 0), (0, 0, 0)),
        ("right_0.25_1.0s", (0, -0.25, 0), (0, 0, 0)),
        ("ascend_0.5_2.0s", (0, 0, 0.5), (0, 0, 0)),
        ("descend_0.3_1.0s", (0, 0, -0.3), (0, 0, 0)),
        ("yaw_left_0.3_1.0s", (0, 0, 0), (0, 0, 0.3)),
        ("yaw_right_0.3_1.0s", (0, 0, 0), (0, 0, -0.3)),
        ("hover", (0, 0, 0), (0, 0, 0)),
    ],
)
def test_verbs_map_to_rep103_twist_components(text: str, linear: tuple, angular: tuple) -> None:
    twist = parse_drone_action(text).twist()
    assert twist.linear == linear and twist.angular == angular


def test_the_drone_flies_what_it_is_told() -> None:
    sim = DroneSim(1, DroneConfig())
    start = sim.pose()
    sim.execute(parse_drone_action("ascend_0.5_2.0s"))
    climbed = sim.pose().z - start.z
    assert 0.9 < climbed <= 1.0  # 1.0 m commanded, less the velocity loop's 53 ms lag
    sim.execute(parse_drone_action("yaw_left_0.8_2.0s"))
    assert sim.pose().yaw == pytest.approx(1.6, abs=0.05)
    before = sim.pose()
    sim.execute(parse_drone_action("forward_0.5_2.0s"))  # body frame: now facing +y
    after = sim.pose()
    assert after.y - before.y == pytest.approx(1.0, abs=0.1)
    assert abs(after.x - before.x) < 0.15  # only the wind pushes sideways
    assert after.z == pytest.approx(before.z, abs=0.01)
    sim.step(HOVER.twist(), 3.0)
    assert sim.pose().z == pytest.approx(after.z, abs=0.01)
    assert max(abs(v) for v in sim.velocity().linear) < 0.05  # wind creep only
    sim.execute(parse_drone_action("descend_0.5_4.0s"))  # 2 m down from 2 m: lands, stays put
    assert sim.pose().z == pytest.approx(DroneConfig().half_size_m[2], abs=0.02)


def test_domains_differ_by_seed_and_each_seed_replays_exactly() -> None:
    ranges = DroneConfig().randomization
    domains = [DroneSim(seed, DroneConfig()).domain for seed in range(8)]
    assert len({d.mass_kg for d in domains}) == 8
    for d in domains:
        assert ranges.mass_scale[0] <= d.mass_kg / DroneConfig().mass_kg <= ranges.mass_scale[1]
        assert math.hypot(*d.wind_n) <= ranges.wind_n[1]
        assert ranges.altimeter_noise_m[0] <= d.altimeter_noise_m <= ranges.altimeter_noise_m[1]
    runs = []
    for _ in range(2):
        sim = DroneSim(5, DroneConfig())
        sim.execute(DroneAction("right", 0.4, 1.5))
        runs.append((sim.pose(), sim.altimeter(), sim.specific_force_z()))
    assert runs[0] == runs[1]


def rmse(errors: list[float]) -> float:
    return float(np.sqrt(np.mean(np.square(errors))))


def test_fusion_beats_the_raw_altimeter_on_synthetic_flight() -> None:
    """A 30 s climb-and-sink profile, IMU at 200 Hz with a 0.25 m/s^2 bias, altimeter 20 Hz."""
    rng = np.random.default_rng(0)
    dt, bias = 0.005, 0.25
    t = np.arange(6000) * dt
    altitude, climb_rate = 1.5 + 0.5 * np.sin(0.4 * t), 0.2 * np.cos(0.4 * t)
    specific_force = 9.81 - 0.08 * np.sin(0.4 * t) + bias + rng.normal(0.0, 0.1, t.size)
    fusion = AltitudeFilter(FusionConfig(initial_altitude_m=1.0))
    raw, fused, climb = [], [], []
    for k in range(t.size):
        fusion.predict(specific_force[k], dt)
        if k % 10 == 0:
            reading = altitude[k] + rng.normal(0.0, 0.3)
            fusion.update(reading)
            if t[k] > 5.0:  # after the filter has converged
                raw.append(reading - altitude[k])
                fused.append(fusion.altitude_m - altitude[k])
                climb.append(fusion.vertical_velocity_mps - climb_rate[k])
    assert rmse(fused) < 0.4 * rmse(raw)
    assert rmse(climb) < 0.08  # m/s; differencing the raw altimeter would give ~8 m/s
    assert fusion.accel_bias_mps2 == pytest.approx(bias, abs=0.05)


def test_fusion_beats_the_raw_altimeter_on_the_simulated_drone() -> None:
    sim = DroneSim(2, DroneConfig())
    fusion = AltitudeFilter(
        FusionConfig(
            initial_altitude_m=sim.altimeter(),
            accel_noise_mps2=sim.domain.accel_noise_mps2,
            altimeter_noise_m=sim.domain.altimeter_noise_m,
        )
    )
    raw, fused = [], []
    for text in ["ascend_0.5_2.0s", "descend_0.3_3.0s", "ascend_0.2_4.0s", "descend_0.5_1.0s"] * 3:
        action = parse_drone_action(text)
        for k in range(round(action.duration_s / 0.01)):
            sim.step(action.twist(), 0.01)
            fusion.predict(sim.specific_force_z(), 0.01)
            if k % 5 == 0:
                reading, truth = sim.altimeter(), sim.pose().z
                fusion.update(reading)
                raw.append(reading - truth)
                fused.append(fusion.altitude_m - truth)
    assert rmse(fused[20:]) < 0.5 * rmse(raw[20:])
