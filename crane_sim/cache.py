"""Where crane_sim keeps what it worked out once: compiled kernels, checked URDFs.

``$CRANE_SIM_CACHE``, else ``$XDG_CACHE_HOME/crane_sim`` (``~/.cache/crane_sim``). Everything in it can
be deleted at any time: it is rebuilt on the next run.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["cache_dir"]


def cache_dir() -> Path:
    """Where compiled libraries live: $CRANE_SIM_CACHE, else $XDG_CACHE_HOME/crane_sim."""
    base = os.environ.get("CRANE_SIM_CACHE")
    if base:
        return Path(base)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "crane_sim"
