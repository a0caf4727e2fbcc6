"""``make verify``'s Table 1 part: the stability rows again, against the committed results.

The stability section of ``config.yaml`` (every backend's agreement with fp32 and raw parse
failures on the shipped default policy's validation frames) runs again with one timed pass per
frame; a row holds when both figures are within :data:`TOLERANCE` of the committed ones. What
can differ between hosts is the backends' arithmetic; the timings are not checked (they depend
on the host). One line per backend; exit 1 if any row does not hold or is missing.
"""

from __future__ import annotations

import json
import sys
from dataclasses import replace

import yaml

from experiments.table1.run import HERE, RESULTS, bench_config, by_backend

TOLERANCE = 0.02
"""Largest difference in agreement or raw parse failures (a share of the frames)."""


def main() -> None:
    from litevla.recipe import RECIPES, ensure_dataset
    from litevla.runtime.bench import measure

    if not RESULTS.exists():
        print(f"{RESULTS} is not committed: no Table 1 rows to check")
        return
    committed = by_backend(json.loads(RESULTS.read_text()), "stability")
    section = yaml.safe_load((HERE / "config.yaml").read_text())["stability"]
    ensure_dataset(RECIPES["default"].dataset)  # the frames scored (the default dataset's)
    config = replace(bench_config(section), warmup=0, repeats=1)
    measured = {row["backend"]: row for row in measure(config)["rows"]}  # one section's
    held = []
    for backend, old in committed.items():
        new = measured.get(backend)
        if new is None:
            print(f"table1 stability {backend}: did not run: DOES NOT HOLD")
            held.append(False)
            continue
        figures = [
            (key, new.get(key, 0.0), old.get(key, 0.0))
            for key in ("agreement", "raw_parse_failures")
        ]
        holds = all(abs(a - b) <= TOLERANCE for _, a, b in figures)
        held.append(holds)
        text = ", ".join(f"{key} {a:.1%} against {b:.1%}" for key, a, b in figures)
        print(f"table1 stability {backend}: {text}: {'holds' if holds else 'DOES NOT HOLD'}")
    print(f"{sum(held)} of {len(held)} Table 1 rows hold")
    sys.exit(0 if all(held) else 1)


if __name__ == "__main__":
    main()
