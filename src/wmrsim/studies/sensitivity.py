"""Sensitivity indices of a sweep's metrics, from SALib, honest about failed samples.

* ``saltelli`` designs give Sobol' first-order (``S1``) and total (``ST``)
  indices, with their confidence intervals (bootstrap, 95 %), and the
  second-order ``S2`` when the design has them
  (``SALib.analyze.sobol.analyze``);
* ``morris`` designs give the elementary effects' ``mu``, ``mu_star`` (with
  its confidence interval) and ``sigma`` (``SALib.analyze.morris.analyze``),
  per unit of each parameter's normalised range (the design's levels run from
  0 to 1 in probability).

A sample that diverged or was refused has no metric. By default the analysis
then refuses, with the count and what to do (:class:`FailedSamples`);
``on_failure="drop"`` leaves out every Saltelli block (or Morris trajectory)
that holds a failed sample, and warns that the indices are then biased
towards the part of the space that ran.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from wmrsim.errors import ConfigError, WmrsimWarning

#: What :func:`indices` does with failed samples.
ON_FAILURE = ("refuse", "drop")
#: Bootstrap resamples of the confidence intervals.
RESAMPLES = 200


class FailedSamples(ValueError):
    """Failed samples stop the analysis: ``count`` of ``total`` (see the message)."""

    def __init__(self, message: str, count: int, total: int) -> None:
        super().__init__(message)
        self.count, self.total = count, total


def _problem(names: Sequence[str]) -> dict[str, Any]:
    return {"num_vars": len(names), "names": list(names), "bounds": [[0.0, 1.0]] * len(names)}


def _blocks(ok: np.ndarray, block: int, on_failure: str, indices: str, blocks_name: str
            ) -> np.ndarray:
    """The mask of whole blocks (``blocks_name``: Saltelli blocks, Morris trajectories)
    without a failed sample, for estimating ``indices``."""
    if on_failure not in ON_FAILURE:
        raise ConfigError("on_failure", on_failure, "'refuse' or 'drop'")
    failed = int((~ok).sum())
    blocks = ok.reshape(-1, block).all(axis=1)
    if failed and on_failure == "refuse":
        raise FailedSamples(
            f"{failed} of {ok.size} samples failed (diverged or refused), so the {indices} "
            "cannot be estimated from the design as drawn: narrow the parameters' bounds to "
            "where the scenario runs (status and reason in the table say why each failed), or "
            f"--on-failure drop to leave out the {blocks_name} that hold them (the indices "
            "are then biased)", failed, ok.size)
    if failed:
        warnings.warn(f"{failed} of {ok.size} samples failed: {int((~blocks).sum())} of "
                      f"{blocks.size} {blocks_name} left out; the indices are biased towards "
                      "where the scenario runs", WmrsimWarning, stacklevel=3)
    if not blocks.any():
        raise FailedSamples(f"every one of the {blocks_name} holds a failed sample ({failed} "
                            f"of {ok.size} failed): nothing to estimate from; narrow the "
                            "bounds", failed, ok.size)
    return blocks


def sobol_indices(names: Sequence[str], y: np.ndarray, ok: np.ndarray, *,
                  second_order: bool = False, on_failure: str = "refuse", seed: int = 0
                  ) -> dict[str, Any]:
    """Sobol' indices of one metric ``y`` over a Saltelli table in its order.

    Returns ``{"S1", "S1_conf", "ST", "ST_conf"}`` (arrays (D,)), ``"S2"`` and
    ``"S2_conf"`` (D, D) with ``second_order``, and ``"blocks"``, the base rows used.
    """
    from SALib.analyze import sobol

    width = len(names)
    block = (2 if second_order else 1) * width + 2
    keep = _blocks(np.asarray(ok, dtype=bool), block, on_failure, "Sobol' indices",
                   "Saltelli blocks")
    values = np.asarray(y, dtype=float).reshape(-1, block)[keep].reshape(-1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a constant metric: 0/0 indices
        result = sobol.analyze(_problem(names), values, calc_second_order=second_order,
                               num_resamples=RESAMPLES, seed=seed)
    out = {key: np.asarray(result[key]) for key in ("S1", "S1_conf", "ST", "ST_conf")}
    if second_order:
        out.update(S2=np.asarray(result["S2"]), S2_conf=np.asarray(result["S2_conf"]))
    out["blocks"] = int(keep.sum())
    return out


def morris_indices(names: Sequence[str], x_unit: np.ndarray, y: np.ndarray, ok: np.ndarray,
                   *, levels: int = 4, on_failure: str = "refuse", seed: int = 0
                   ) -> dict[str, Any]:
    """Morris measures of one metric ``y`` over a Morris table in its order; ``x_unit`` is
    the design on the unit cube (:func:`~wmrsim.studies.designs.morris_unit_points`).

    Returns ``{"mu", "mu_star", "mu_star_conf", "sigma"}`` (arrays (D,)) and
    ``"trajectories"``, the trajectories used.
    """
    from SALib.analyze import morris

    width = len(names)
    keep = _blocks(np.asarray(ok, dtype=bool), width + 1, on_failure, "Morris measures",
                   "Morris trajectories")
    x = np.asarray(x_unit, dtype=float).reshape(-1, width + 1, width)[keep].reshape(-1, width)
    values = np.asarray(y, dtype=float).reshape(-1, width + 1)[keep].reshape(-1)
    result = morris.analyze(_problem(names), x, values, num_resamples=RESAMPLES,
                            num_levels=levels, seed=seed)
    out = {key: np.asarray(result[key], dtype=float) for key in ("mu", "mu_star",
                                                                 "mu_star_conf", "sigma")}
    out["trajectories"] = int(keep.sum())
    return out
