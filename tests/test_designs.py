"""Designs of parameter studies (wmrsim.studies.designs): each checked against what defines it.

A grid against ``itertools.product``; random draws against their distributions'
moments (to five standard errors); Sobol' and Latin-hypercube designs against
their stratification (one point in each stratum of every parameter); and every
design's rows against themselves read in other chunks (a row depends on its
index, never on the chunking).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy import stats

from wmrsim import ConfigError
from wmrsim.studies.designs import (
    BLOCK,
    Distribution,
    Levels,
    design_points,
    grid_size,
)

UNIT = Distribution("uniform", (0.0, 1.0))


def chunked(design, parameters, seed, total, size):
    """The whole table read in chunks of ``size`` rows."""
    return np.vstack([design_points(design, parameters, seed, total, start,
                                    min(size, total - start))
                      for start in range(0, total, size)])


def test_a_grid_is_the_cartesian_product_with_the_last_parameter_fastest():
    levels = [Levels.listed([5.0, 10.0, 15.0]), Levels.linspace([0.0, 0.2, 5]),
              Levels.listed([-1.0, 1.0])]
    assert grid_size(levels) == 30
    table = design_points("grid", levels, 0, None, 0, 30)
    expected = list(itertools.product([5.0, 10.0, 15.0], [0.0, 0.05, 0.1, 0.15, 0.2],
                                      [-1.0, 1.0]))
    np.testing.assert_allclose(table, expected, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(chunked("grid", levels, 0, 30, 7), table)
    np.testing.assert_array_equal(design_points("grid", levels, 0, 30, 11, 4), table[11:15])


@pytest.mark.parametrize("design", ["random", "sobol", "lhs"])
def test_a_row_depends_on_its_index_not_on_the_chunking(design):
    parameters = [UNIT, Distribution("normal", (0.5, 0.05)), Distribution("lognormal",
                                                                          (0.0, 0.3))]
    total = 2 * BLOCK + 512  # rows across block boundaries (a power of two for sobol below)
    total = 1 << (total.bit_length()) if design == "sobol" else total
    whole = design_points(design, parameters, 7, total, 0, total)
    for size in (1000, BLOCK, 3 * BLOCK + 1):
        np.testing.assert_array_equal(chunked(design, parameters, 7, total, size), whole)
    assert not np.array_equal(design_points(design, parameters, 8, total, 0, total), whole)
    assert np.all(np.isfinite(whole))


def test_random_draws_follow_their_distributions():
    n = 20000
    parameters = [Distribution("uniform", (5.0, 15.0)), Distribution("normal", (0.5, 0.05)),
                  Distribution("lognormal", (0.1, 0.3)),
                  Distribution("truncnormal", (0.0, 1.0, -0.5, 2.0))]
    table = design_points("random", parameters, 3, n, 0, n)
    assert table[:, 0].min() >= 5.0 and table[:, 0].max() <= 15.0
    assert abs(table[:, 0].mean() - 10.0) < 5 * (10.0 / np.sqrt(12)) / np.sqrt(n)
    assert abs(table[:, 1].mean() - 0.5) < 5 * 0.05 / np.sqrt(n)
    assert abs(table[:, 1].std() - 0.05) < 5 * 0.05 / np.sqrt(2 * n)
    logs = np.log(table[:, 2])
    assert abs(logs.mean() - 0.1) < 5 * 0.3 / np.sqrt(n)
    assert table[:, 3].min() >= -0.5 and table[:, 3].max() <= 2.0
    truncated = stats.truncnorm(-0.5, 2.0)
    assert abs(table[:, 3].mean() - truncated.mean()) < 5 * truncated.std() / np.sqrt(n)
    for column, law in ((0, stats.uniform(5.0, 10.0)), (1, stats.norm(0.5, 0.05)),
                        (3, truncated)):
        assert stats.kstest(table[:, column], law.cdf).pvalue > 1e-3


@pytest.mark.parametrize("design", ["sobol", "lhs"])
def test_space_filling_designs_put_one_point_in_each_stratum(design):
    """Scrambled Sobol' at 2^m points and a Latin hypercube at any n both have exactly one
    point in each of the n equal-probability strata of every parameter."""
    n = 1024
    parameters = [UNIT, UNIT, Distribution("uniform", (-2.0, 6.0))]
    table = design_points(design, parameters, 11, n, 0, n)
    for j, (low, high) in enumerate([(0.0, 1.0), (0.0, 1.0), (-2.0, 6.0)]):
        strata = np.floor((table[:, j] - low) / (high - low) * n).astype(int)
        np.testing.assert_array_equal(np.sort(strata), np.arange(n))


def test_bad_designs_are_refused_by_name():
    cases = [
        (lambda: design_points("sobol", [UNIT], 0, 1000, 0, 10), r"design.samples.*512 or 1024"),
        (lambda: design_points("halton", [UNIT], 0, 8, 0, 8), r"design.type.*grid, random"),
        (lambda: design_points("random", [Levels.listed([1.0, 2.0])], 0, 8, 0, 8),
         r"a distribution .*random design"),
        (lambda: design_points("grid", [UNIT], 0, None, 0, 1), "values or linspace"),
        (lambda: design_points("grid", [Levels.listed([1.0, 2.0])], 0, 5, 0, 1),
         r"design.samples.*nothing, or 2"),
        (lambda: design_points("random", [UNIT], 0, None, 0, 1), "design.samples"),
        (lambda: design_points("random", [UNIT], 0, 0, 0, 0), "design.samples"),
        (lambda: design_points("random", [UNIT], -1, 8, 0, 8), "design.seed"),
        (lambda: design_points("random", [UNIT], 0, 8, 4, 8), r"rows 4 to 11"),
        (lambda: Distribution("uniform", (2.0, 1.0), "robot.mass"), r"robot.mass.uniform.*low"),
        (lambda: Distribution("normal", (0.5, -0.1), "friction.viscous"),
         r"friction.viscous.normal\[1\].*positive standard deviation"),
        (lambda: Distribution("normal", (0.5,), "friction.viscous"), r"\[mean, std\]"),
        (lambda: Distribution("beta", (1.0, 2.0), "robot.mass"), r"robot.mass.*uniform"),
        (lambda: Distribution("uniform", ("5", 6.0), "robot.mass"), r"robot.mass.uniform\[0\]"),
        (lambda: Distribution("uniform", (float("nan"), 6.0)), r"uniform\[0\]"),
        (lambda: Levels.listed([1.0, 1.0], "input.wrench[2]"), r"input.wrench\[2\].values"),
        (lambda: Levels.listed([], "robot.mass"), "non-empty"),
        (lambda: Levels.linspace([0.0, 1.0, 1], "robot.mass"), r"linspace\[2\]"),
        (lambda: Levels.linspace([0.0, 1.0, 2.5], "robot.mass"), r"linspace\[2\]"),
        (lambda: Levels.linspace([1.0, 1.0, 5], "robot.mass"), r"robot.mass.linspace"),
        (lambda: Distribution("uniform", (-1e308, 1e308), "robot.mass"), "finite number"),
        (lambda: design_points("random", [Distribution("normal", (0.0, 1e308), "robot.mass")],
                               0, 10**5, 0, 10**5), r"robot.mass.*overflowed"),
        (lambda: design_points("random", [UNIT], 0, 2**50, 0, 2**40), r"count.*in chunks"),
        (lambda: design_points("lhs", [UNIT], 0, 2**50, 0, 8), r"design.samples.*hypercube"),
        (lambda: design_points("grid", [Levels.linspace([0.0, 1.0, 10**5])] * 4, 0, None, 0,
                               1), r"parameters.*1e\+20 samples"),
    ]
    for call, match in cases:
        with pytest.raises(ConfigError, match=match):
            call()
