"""What the sweeping experiments share: measurements kept beside the settings that made them,
and one command line (``--render-only``, ``--policies`` to share the work between processes)."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any


def cached(path: Path, key: dict[str, Any], measure: Callable[[], Any]) -> Any:
    """``measure()``, or its saved result when it was measured with the same ``key``."""
    if path.exists() and (saved := json.loads(path.read_text()))["key"] == key:
        return saved["cell"]
    cell = measure()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"key": key, "cell": cell}, indent=2) + "\n")
    return cell


def main(
    description: str,
    config: Path,
    results: Path,
    run: Callable[..., dict[str, Any]],
    render: Callable[[dict[str, Any]], Path],
    policies_help: str,
) -> None:
    """Run the sweep in ``config`` and render it, or only re-render the saved ``results``, or
    measure some policies only (rendering needs a run of them all)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--config", type=Path, default=config)
    parser.add_argument("--render-only", action="store_true")
    parser.add_argument("--policies", nargs="+", help=policies_help)
    args = parser.parse_args()
    if args.policies:
        run(args.config, args.policies)
        return
    measured = json.loads(results.read_text()) if args.render_only else run(args.config)
    print(f"wrote {render(measured)}")
