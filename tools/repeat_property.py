"""Run the joint-limit property test many times, for both engines (issue 21).

Each run calls ``tests/limits/test_joint_limits.py::test_commands_never_leave_the_limits``
once per engine: hypothesis draws its examples (60 a run) with a fresh random seed
each time.  Prints the failures as they happen and a count every 50 runs; exits 1
if any run failed.

    .venv/bin/python tools/repeat_property.py 500      # 500 runs x 2 engines, ~20 min
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=int, nargs="?", default=500, help="how many runs (default 500)")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    mod = importlib.import_module("tests.limits.test_joint_limits")
    fails = {"python": 0, "native": 0}
    t0 = time.monotonic()
    for i in range(args.runs):
        for engine in fails:
            try:
                mod.test_commands_never_leave_the_limits(engine=engine)
            except Exception as exc:      # a failing example: count it, say it, go on
                fails[engine] += 1
                print(f"run {i} {engine}: FAILED {type(exc).__name__}: {str(exc)[:300]}",
                      flush=True)
        if i % 50 == 49:
            print(f"{i + 1} runs, failures {fails}, {time.monotonic() - t0:.0f} s", flush=True)
    print(f"{args.runs} runs per engine: failures {fails}")
    return 1 if any(fails.values()) else 0


if __name__ == "__main__":
    sys.exit(main())
