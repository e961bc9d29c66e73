"""Collection rules for the whole checkout (the doctests of ``src/`` and ``tests/``).

A module that imports an optional tool the README names at its top cannot be imported
for its doctests without it: it is left out then, and the report's header says so (its
tests, in ``tests/``, skip with the reason).
"""

from __future__ import annotations

import importlib.util

#: Modules that need an optional tool to be imported, and the tool.
OPTIONAL = {"src/wmrsim/gym/sb3.py": "stable_baselines3"}

collect_ignore = [path for path, tool in OPTIONAL.items()
                  if importlib.util.find_spec(tool) is None]


def pytest_report_header(config: object) -> list[str]:
    return [f"not collected for doctests, {OPTIONAL[path]} not installed: {path}"
            for path in collect_ignore]
