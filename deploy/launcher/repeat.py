#!/usr/bin/python3
"""hil-repeat SCENARIO --runs N --out DIR: the entry script of deploy/hil-repeat (hil/repeat.py)."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from hil.repeat import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
