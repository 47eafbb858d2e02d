"""Whether a process still runs, for the lock and marker files that name their writer's PID."""

from __future__ import annotations

import os


def process_alive(pid: int) -> bool:
    """True when a process with ``pid`` exists (also when it belongs to another user)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
