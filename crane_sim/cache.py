"""Where crane_sim keeps what it worked out once: compiled kernels, checked URDFs.

``$CRANE_SIM_CACHE``, else ``$XDG_CACHE_HOME/crane_sim`` (``~/.cache/crane_sim``). Everything in it can
be deleted at any time: it is rebuilt on the next run.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

__all__ = ["cache_dir", "installed_identity"]


def cache_dir() -> Path:
    """Where compiled libraries live: $CRANE_SIM_CACHE, else $XDG_CACHE_HOME/crane_sim."""
    base = os.environ.get("CRANE_SIM_CACHE")
    if base:
        return Path(base)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "crane_sim"


def installed_identity(package: str) -> str:
    """What identifies the installed ``package`` in a cache key, found without importing it or
    importlib.metadata (~25 ms of CPU, in each process of a command that reads a cache): the path,
    size and modification time of its ``__init__``, which an upgrade or reinstall writes anew.
    Where that is no file (a namespace package, one imported from a zip, a frozen one), where it
    comes from; "absent" when it is not installed."""
    spec = importlib.util.find_spec(package)
    if spec is None:
        return "absent"
    try:
        stat = os.stat(spec.origin)  # TypeError: no origin (a namespace package)
    except (OSError, TypeError):
        return f"{spec.origin}:{list(spec.submodule_search_locations or ())}"
    return f"{spec.origin}:{stat.st_size}:{stat.st_mtime_ns}"
