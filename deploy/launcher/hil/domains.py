"""The DDS domain of a run: the first free one of 20..232 from a pid-based start, held by an flock on
/tmp/hil-dds-domains/D.lock for as long as the run keeps the returned file open (the kernel drops the lock when
the process ends, crashed or not). The multi-process C++ tests claim theirs the same way
(tests/support/child_process.hpp, unique_domain_id), so scenarios and tests that run at the same time on one
machine never meet on a domain. Before, the pid alone chose it (20 + pid % 200): two runs at a time met about
once in 200 pairs, and a run without [host.*] namespaces shares the machine's network with every other."""
from __future__ import annotations

import fcntl
import os
from pathlib import Path

LOCK_DIR = Path("/tmp/hil-dds-domains")
FIRST, LAST = 20, 232  # 0..19 are left to the user's own DDS applications; 232 is Fast DDS's last


def claim_domain(start: int | None = None, lock_dir: Path = LOCK_DIR):
    """(domain, open lock file): keep the file open for the run. With every domain held, or no lock directory,
    the pid's choice and None."""
    span = LAST - FIRST + 1
    start = (os.getpid() if start is None else start) % span
    try:
        lock_dir.mkdir(mode=0o1777, exist_ok=True)
        os.chmod(lock_dir, 0o1777)
    except OSError:
        pass
    for i in range(span):
        d = FIRST + (start + i) % span
        try:  # read-only: flock needs no write access, so another user's lock file serves too
            f = os.fdopen(os.open(lock_dir / f"{d}.lock", os.O_RDONLY | os.O_CREAT | os.O_CLOEXEC, 0o666), "rb")
        except OSError:
            continue
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return d, f
        except OSError:
            f.close()
    return FIRST + start, None
