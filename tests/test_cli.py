"""The ``litevla`` command: benchmarks take their own options, everything else is strict."""

from pathlib import Path

import pytest

from litevla.cli import build_parser, main


def test_benchmarks_receive_their_own_options(monkeypatch):
    received = {}
    monkeypatch.setattr("litevla.runtime.bench.main", lambda argv: received.setdefault("a", argv))
    main(["bench", "latency", "--set", "repeats=3", "--json", "rows.json"])
    assert received["a"] == ["--set", "repeats=3", "--json", "rows.json"]


def test_other_commands_refuse_unknown_options(capsys):
    with pytest.raises(SystemExit):
        main(["data", "card", "runs/x", "--bogus"])
    assert "unrecognized arguments: --bogus" in capsys.readouterr().err


def test_eval_takes_every_backend():
    args = build_parser().parse_args(["eval", "sim", "--policy", "x", "--backend", "gguf"])
    assert args.backend == "gguf"


def test_a_bad_set_is_a_usage_error_that_names_the_field(capsys):
    with pytest.raises(SystemExit):
        main(["export-gguf", "ckpt", "--out", "gguf", "--set", "quant=Q3_K"])
    assert "ExportConfig.quant must be one of Q4_0" in capsys.readouterr().err


@pytest.mark.parametrize("command", [["export-gguf"], ["quantize", "--mode", "hybrid"]])
def test_export_and_quantize_take_a_shipped_checkpoint_by_its_short_name(monkeypatch, command):
    from litevla.shipped import checkpoint_path

    received = {}
    record = lambda checkpoint, *rest: received.setdefault("checkpoint", checkpoint)  # noqa: E731
    monkeypatch.setattr("litevla.edge.export.export_gguf", record)
    monkeypatch.setattr("litevla.runtime.quantize.quantize", record)
    main([command[0], "default", "--out", "out", *command[1:]])
    assert received["checkpoint"] == checkpoint_path("default") != Path("default")


def test_bench_latency_reads_every_field_from_config_and_set(tmp_path, monkeypatch):
    import litevla.runtime.bench as bench

    measured = {}
    monkeypatch.setattr(bench, "measure", lambda config: measured.setdefault("c", config))
    monkeypatch.setattr(bench, "print_table", lambda rows: None)
    config_file = tmp_path / "latency.yaml"
    config_file.write_text("threads: 4\nbackends: [torch, gguf]\n")
    bench.main(["--config", str(config_file), "--set", "checkpoint=runs/x", "--set", "threads=1"])
    config = measured["c"]
    assert config.threads == 1 and config.backends == ("torch", "gguf")
    assert config.checkpoint == Path("runs/x")


def test_the_help_of_every_subcommand_builds_without_torch_mujoco_pandas_or_yaml():
    import subprocess
    import sys

    script = """
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("torch", "transformers", "mujoco", "pandas", "yaml"):
            raise ImportError(name)
sys.meta_path.insert(0, Block())
from litevla.cli import build_parser
print(len(build_parser().format_help()) > 0)
"""
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip() == "True"


def test_train_takes_a_recipe_by_name_and_refuses_an_unknown_one(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["train", "--recipe", "plan", "--help"])
    assert exit_info.value.code == 0 and "--recipe NAME" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="no recipe 'fast'; the recipes are default, plan"):
        main(["train", "--recipe", "fast"])
    with pytest.raises(SystemExit, match="--recipe takes no --config or --set"):
        main(["train", "--recipe", "plan", "--set", "seed=1"])


def test_sensitivity_refuses_a_folder_that_is_not_a_prepared_dataset(tmp_path):
    with pytest.raises(SystemExit, match=r"is not a prepared dataset \(no samples.parquet\)"):
        main(["eval", "sensitivity", "--policy", "default", "--dataset", str(tmp_path)])
