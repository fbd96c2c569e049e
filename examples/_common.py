"""Shared by the example scripts: an output folder and a result file (read by tests/test_examples.py)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def output_dir(description: str) -> Path:
    """Parse ``--out DIR`` (default ``examples-out/<script name>``) and create the folder."""
    import __main__

    parser = argparse.ArgumentParser(description=description)
    default = Path("examples-out") / Path(getattr(__main__, "__file__", "example")).stem
    parser.add_argument("--out", type=Path, default=default, help=f"output folder (default: {default})")
    out = parser.parse_args().out
    out.mkdir(parents=True, exist_ok=True)
    return out


def write_result(out: Path, result: dict) -> None:
    """Write the example's key numbers to ``out/result.json`` and print them."""
    (out / "result.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    for key, value in result.items():
        print(f"  {key}: {value}")
