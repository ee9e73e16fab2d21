"""The plain QP assembler: costs summed on their blocks, constraints and bounds at their rows."""

import numpy as np
import pytest

from controller.wbc.qp_types import INF, Bound, Equality, Inequality, Objective, Residual, assemble, sum_costs


def test_sum_costs_adds_every_cost_on_its_block():
    """½ xᵀ H x + gᵀ x = Σ ½ ‖J x[at] − r‖²_W + Σ (½ x[at]ᵀ H x[at] + cᵀ x[at]) − Σ ½ rᵀ W r."""
    rng = np.random.default_rng(3)
    n = 7
    M = rng.normal(size=(2, 2))
    costs = [Residual(rng.normal(size=(2, 3)), rng.normal(size=2), rng.uniform(1, 2, 2), slice(1, 4)),
             Residual(rng.normal(size=(3, 3)), rng.normal(size=3), rng.uniform(1, 2, 3), slice(1, 4)),
             Residual(rng.normal(size=(1, 2)), rng.normal(size=1), rng.uniform(1, 2, 1), slice(5, 7)),
             Objective(rng.uniform(1, 2, n), rng.normal(size=n)),
             Objective(M @ M.T, rng.normal(size=2), slice(0, 2)),
             Objective(rng.uniform(1, 2, 3), rng.normal(size=3), slice(4, 7))]
    H, g = sum_costs(n, costs)
    for x in rng.normal(size=(3, n)):
        expected = 0.0
        for c in costs:
            y = x[c.at]
            if isinstance(c, Residual):
                e = c.J @ y - c.r
                expected += 0.5 * e @ (c.w * e) - 0.5 * c.r @ (c.w * c.r)
            else:
                Hy = c.H * y if c.H.ndim == 1 else c.H @ y
                expected += 0.5 * y @ Hy + c.c @ y
        assert 0.5 * x @ H @ x + g @ x == pytest.approx(expected, rel=1e-12)
    np.testing.assert_allclose(H, H.T, atol=1e-12)


def test_assemble_writes_each_constraint_at_its_rows_and_columns():
    A1, C1, C2 = np.ones((1, 2)), np.full((2, 3), 2.0), np.full((1, 5), 3.0)
    problem = assemble(5, [Objective(np.ones(5), np.zeros(5))], [Equality(A1, np.array([4.0]), slice(3, 5))],
                       [Inequality(C1, -np.ones(2), np.ones(2), slice(0, 3)), Inequality(C2, [0.0], [9.0])])
    np.testing.assert_array_equal(problem.A, [[0, 0, 0, 1, 1]])
    np.testing.assert_array_equal(problem.C, [[2, 2, 2, 0, 0], [2, 2, 2, 0, 0], [3, 3, 3, 3, 3]])
    np.testing.assert_array_equal(problem.l, [-1, -1, 0])
    np.testing.assert_array_equal(problem.u, [1, 1, 9])
    np.testing.assert_array_equal(problem.b, [4])
    np.testing.assert_array_equal(problem.lb, [-INF] * 5)  # no bounds: every variable free
    np.testing.assert_array_equal(problem.ub, [INF] * 5)


def test_assemble_writes_each_bound_at_its_block_and_leaves_the_rest_free():
    costs = [Objective(np.ones(4), np.zeros(4))]
    problem = assemble(4, costs, [Equality(np.ones((1, 4)), np.zeros(1))],
                       [Inequality(np.ones((1, 4)), [-1.0], [1.0])],
                       [Bound(np.array([-2.0, 0.0]), np.array([2.0, 5.0]), slice(1, 3))])
    np.testing.assert_array_equal(problem.lb, [-INF, -2, 0, -INF])
    np.testing.assert_array_equal(problem.ub, [INF, 2, 5, INF])
