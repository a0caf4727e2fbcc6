"""The roadmap index: every phase imports light, and the README table says what PHASES says."""

import importlib
import subprocess
import sys
from pathlib import Path

from roadmap import PHASES

ROADMAP = Path(__file__).resolve().parents[2] / "roadmap"


def test_phases_cover_the_papers_six_with_three_subphases_each() -> None:
    assert [phase.number for phase in PHASES] == [1, 2, 3, 4, 5, 6]
    for phase in PHASES:
        assert len(phase.paper_subphases) == 3, phase.name
        assert phase.reference and phase.not_done, phase.name
        importlib.import_module(phase.package)


def test_phase_packages_import_without_torch_mujoco_or_rclpy() -> None:
    packages = ", ".join(phase.package for phase in PHASES[1:])
    code = (
        f"import sys, roadmap, {packages}\n"
        "heavy = [m for m in ('torch', 'mujoco', 'rclpy', 'peft') if m in sys.modules]\n"
        "assert not heavy, heavy"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=ROADMAP.parent, capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr


def test_the_readme_table_has_a_true_row_per_phase() -> None:
    rows = [
        line
        for line in (ROADMAP / "README.md").read_text().splitlines()
        if line.startswith("| ") and line[2].isdigit()
    ]
    assert len(rows) == len(PHASES)
    for row, phase in zip(rows, PHASES, strict=True):
        cells = [cell.strip() for cell in row.strip("|").split("|")]
        assert cells[0] == str(phase.number)
        assert cells[1] == phase.name
        assert cells[2] == "; ".join(phase.paper_subphases)
        assert cells[3] == f"`{phase.package}`"
        assert cells[4] == phase.reference
        assert cells[5] == phase.not_done
