#!/usr/bin/python3
"""hil-launch SCENARIO.toml --out DIR [--set VAR=VALUE ...] [--bin DIR]: run one scenario end to end.

The entry script of deploy/hil-launch (and of hil-compare's runs, and of a run re-started inside
deploy/vcan-run); the launcher itself is the package hil/ beside this file (hil/__init__.py lists its modules,
hil/cli.py is this command line).
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from hil.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
