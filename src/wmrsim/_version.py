"""The installed version of wmrsim, read from the package metadata once."""

from __future__ import annotations

from functools import lru_cache


@lru_cache(maxsize=1)
def version() -> str:
    """The installed distribution's version, ``"0.0.0"`` when running from a bare source tree."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as installed

    try:
        return installed("wmrsim")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        return "0.0.0"
