"""``--set key=value`` overrides: typed, nested, and loud about typos."""

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import pytest

from litevla.config import ConfigError, check_choices, from_mapping, override


@dataclass(frozen=True)
class Inner:
    rate_hz: float = 10.0
    name: str = "camera"


@dataclass(frozen=True)
class Outer:
    episodes: int = 4
    enabled: bool = True
    size: tuple[int, int] = (224, 224)
    root: Path = Path("runs")
    inner: Inner = field(default_factory=Inner)


def test_overrides_apply_in_order_with_types_and_nesting():
    config = override(
        Outer(),
        ["episodes=8", "enabled=false", "size=[256, 256]", "root=/tmp/x", "inner.rate_hz=15"],
    )
    assert config == Outer(8, False, (256, 256), Path("/tmp/x"), Inner(15.0, "camera"))
    assert isinstance(config.inner.rate_hz, float)
    assert Outer().episodes == 4, "the original config is frozen and untouched"


@pytest.mark.parametrize(
    ("assignment", "message"),
    [
        ("episode=8", "has no field 'episode'"),
        ("episodes=eight", "expected int"),
        ("episodes=true", "expected int"),
        ("inner.rate_hz=fast", "expected float"),
        ("episodes.x=1", "not a nested config"),
        ("episodes", "key=value"),
    ],
)
def test_bad_overrides_name_the_problem(assignment, message):
    with pytest.raises(ValueError, match=message):
        override(Outer(), [assignment])


def test_float_fields_take_exponent_notation_that_yaml_reads_as_text():
    assert override(Outer(), ["inner.rate_hz=1e-3"]).inner.rate_hz == pytest.approx(1e-3)


def test_to_json_turns_nested_configs_paths_and_tuples_into_json_values():
    from litevla.config import to_json
    from litevla.training.config import TrainConfig

    value = to_json({"train": TrainConfig(), "seed": 3})
    assert value["seed"] == 3
    assert value["train"]["dataset"] == "runs/data/sim_default"
    assert value["train"]["lora"]["target_modules"][0] == "q_proj"
    assert value == to_json({"seed": 3, "train": TrainConfig()})
    assert to_json(TrainConfig(seed=1)) != to_json(TrainConfig())


@dataclass(frozen=True)
class Choosy:
    mode: Literal["fast", "exact"] = "fast"
    folder: Path | None = None

    def __post_init__(self):
        check_choices(self)


def test_literal_fields_refuse_other_values_and_optional_paths_become_paths():
    assert override(Choosy(), ["folder=runs/x"]).folder == Path("runs/x")
    assert from_mapping(Choosy(), {"mode": "exact"}).mode == "exact"
    with pytest.raises(ConfigError, match=r"Choosy\.mode must be one of fast, exact, not 'slow'"):
        override(Choosy(), ["mode=slow"])
    with pytest.raises(ValueError, match=r"Choosy\.mode"):
        Choosy(mode="slow")
