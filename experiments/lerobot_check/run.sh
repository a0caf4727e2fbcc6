#!/usr/bin/env bash
# LiteVLA <-> LeRobotDataset v3.0 checked with lerobot's own dataset code (README.md here).
# Usage: experiments/lerobot_check/run.sh [WORK_DIR]
# LITEVLA_PYTHON: the project's python (with litevla[sim,video]); LEROBOT_PYTHON: the venv's.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
work=${1:-/tmp/litevla-lerobot-check}
litevla=(${LITEVLA_PYTHON:-.venv/bin/python} -m litevla.cli)
lerobot=${LEROBOT_PYTHON:-/work/venvs/datasets-lerobot/bin/python}
rm -rf "$work" && mkdir -p "$work"
set -x
# A recording the project has not seen: arena seeds far from the default data's.
MUJOCO_GL=egl "${litevla[@]}" sim record --episodes 4 --seed 4242 --out "$work/sim"
"${litevla[@]}" data prepare "$work/sim"
"${litevla[@]}" data export-lerobot "$work/sim" --out "$work/export"
"${litevla[@]}" data export-lerobot "$work/sim" --out "$work/export-video" --video
"$lerobot" "$here/check_with_lerobot.py" read "$work/export" "$work/export-video"
# The other way: lerobot writes a LeKiwi-style dataset, LiteVLA imports and prepares it.
"$lerobot" "$here/check_with_lerobot.py" write "$work/lekiwi"
"$lerobot" "$here/check_with_lerobot.py" write "$work/lekiwi-video" --video
"${litevla[@]}" data import-lerobot "$work/lekiwi" --out "$work/from-lekiwi"
"${litevla[@]}" data import-lerobot "$work/lekiwi-video" --out "$work/from-lekiwi-video"
"${litevla[@]}" data prepare "$work/from-lekiwi"
"${litevla[@]}" data prepare "$work/from-lekiwi-video"
# LeKiwi's theta.vel is deg/s: 28.65 deg/s must come back as turn_left_0.5 (rad/s).
for imported in "$work/from-lekiwi" "$work/from-lekiwi-video"; do
  "${litevla[0]}" -c "import pandas as pd, sys
counts = pd.read_parquet(sys.argv[1] + '/samples.parquet')['action'].value_counts().to_dict()
assert counts == {'forward_0.2_0.5s': 18, 'turn_left_0.5_0.5s': 18, 'stop': 12}, counts
print(sys.argv[1], counts)" "$imported"
done
