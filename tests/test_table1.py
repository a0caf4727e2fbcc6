"""Table 1's verdicts follow the tolerances in expected.yaml."""

from pathlib import Path

import yaml

from experiments.table1 import run as table1

TABLE1 = Path(__file__).resolve().parents[1] / "experiments" / "table1"


def results(hybrid_s, nf4_s, hybrid_size, agreements):
    def row(backend, median, size, agreement):
        return {
            "backend": backend,
            "median_s": median,
            "speedup": 10.0 / median,
            "size_ratio": size,
            "agreement": agreement,
            "raw_parse_failures": 0.0,
        }

    latency = [row("torch", 10.0, 1.0, 1.0), row("bnb-hybrid", hybrid_s, hybrid_size, 1.0)]
    latency.append(row("bnb-nf4", nf4_s, 0.24, 1.0))
    stability = [row("bnb-hybrid", 1, 1, agreements[0]), row("bnb-nf4", 1, 1, agreements[1])]
    return {"latency": {"rows": latency}, "stability": {"rows": stability}}


def test_the_paper_shape_is_reproduced_and_its_opposite_is_not():
    expected = yaml.safe_load((TABLE1 / "expected.yaml").read_text())
    as_paper = table1.verdicts(results(1.1, 0.9, 0.25, (0.99, 0.80)), expected)
    assert [v[-1] for v in as_paper] == ["reproduced"] * 4
    opposite = table1.verdicts(results(12.0, 15.0, 0.40, (0.80, 0.79)), expected)
    assert [v[-1] for v in opposite] == ["not reproduced"] * 4


def test_the_deployment_bars_need_speed_size_agreement_and_a_fast_small_image():
    bars = yaml.safe_load((TABLE1 / "expected.yaml").read_text())["deployment"]

    def run(speedup, size, agreement, gguf_s, small_s=0.15):
        latency = [
            {"backend": bars["backend"], "speedup": speedup, "size_ratio": size, "median_s": 1.0},
            {"backend": "torch-bf16", "median_s": 1.0},
            {"backend": "gguf", "median_s": gguf_s},
        ]
        stability = [{"backend": bars["backend"], "agreement": agreement}]
        small = [{"backend": bars["backend"], "median_s": small_s, "min_s": small_s}]
        verdicts = table1.deployment_verdicts(
            {
                "latency": {"rows": latency},
                "stability": {"rows": stability},
                "small_image": {"rows": small, "meta": {"side": 256}},
            },
            bars,
        )
        return [v[-1] for v in verdicts]

    assert run(2.5, 0.24, 0.99, 1.1) == ["met", "met", "met"]
    assert run(2.5, 0.24, 0.99, 1.1, small_s=0.2) == ["met", "met", "met"], "at the bar"
    assert run(2.5, 0.24, 0.99, 1.1, small_s=0.21) == ["met", "met", "not met"]
    assert run(2.5, 0.26, 0.99, 1.3, small_s=0.21) == ["not met", "not met", "not met"]
    assert run(1.9, 0.24, 0.99, 1.1)[0] == "not met"
    assert run(2.5, 0.24, 0.97, 1.1)[0] == "not met"
