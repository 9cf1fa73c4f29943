#!/usr/bin/python3
"""hil-compare COMPARISON.toml --out DIR: the entry script of deploy/hil-compare (hil/compare.py)."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from hil.compare import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
