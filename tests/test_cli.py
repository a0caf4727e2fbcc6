"""The ``litevla`` command: benchmarks take their own options, everything else is strict."""

import pytest

from litevla.cli import build_parser, main


def test_benchmarks_receive_their_own_options(monkeypatch):
    received = {}
    monkeypatch.setattr("litevla.runtime.bench.main", lambda argv: received.setdefault("a", argv))
    main(["bench", "latency", "--arch", "smolvlm-256m", "--repeats", "3"])
    assert received["a"] == ["--arch", "smolvlm-256m", "--repeats", "3"]


def test_other_commands_refuse_unknown_options(capsys):
    with pytest.raises(SystemExit):
        main(["data", "card", "runs/x", "--bogus"])
    assert "unrecognized arguments: --bogus" in capsys.readouterr().err


def test_eval_takes_every_backend():
    args = build_parser().parse_args(["eval", "sim", "--policy", "x", "--backend", "gguf"])
    assert args.backend == "gguf"
