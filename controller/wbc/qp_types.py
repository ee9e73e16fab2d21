"""The QP as values: costs, constraints, and the plain assembler that sums them.

Decision variables x = [q̈ (nv), f (3 per sole corner, world frame)]. Every piece names the
contiguous block `at` of x it acts on (a slice, all of x by default), so a task on q̈ carries
only its q̈ columns. Costs are `Objective` (½ yᵀ H y + cᵀ y) or `Residual` (½ ‖J y − r‖²_W, a
task in least-squares form); constraints are `Equality` (A y = b), `Inequality`
(l ≤ C y ≤ u) and `Bound` (l ≤ y ≤ u, proxsuite's box constraints: no matrix rows).
`assemble` sums the costs and stacks the constraints into a `QPProblem` that tests can inspect
and the solver solves (DESIGN §5, STYLE "The QP as values").
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np

INF = 1e20  # proxsuite's "no bound"
ALL = slice(None)


class Objective(NamedTuple):
    """½ yᵀ H y + cᵀ y over y = x[at]; H is (m, m), or (m,) holding a diagonal H."""

    H: np.ndarray
    c: np.ndarray
    at: slice = ALL


class Residual(NamedTuple):
    """½ ‖J y − r‖²_W over y = x[at], W = diag(w): the Objective H = Jᵀ W J, c = −Jᵀ W r."""

    J: np.ndarray
    r: np.ndarray
    w: np.ndarray
    at: slice = ALL


class Equality(NamedTuple):
    """A y = b over y = x[at]."""

    A: np.ndarray
    b: np.ndarray
    at: slice = ALL


class Inequality(NamedTuple):
    """l ≤ C y ≤ u over y = x[at]."""

    C: np.ndarray
    l: np.ndarray
    u: np.ndarray
    at: slice = ALL


class Bound(NamedTuple):
    """l ≤ y ≤ u over y = x[at], elementwise (±INF: unbounded)."""

    l: np.ndarray
    u: np.ndarray
    at: slice = ALL


class QPProblem(NamedTuple):
    """min ½ xᵀ H x + gᵀ x  s.t.  A x = b,  l ≤ C x ≤ u,  lb ≤ x ≤ ub (±INF where unbounded).

    A fresh value every tick: nothing in it is reused or overwritten by the next build."""

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    l: np.ndarray
    u: np.ndarray
    lb: np.ndarray
    ub: np.ndarray


def assemble(n: int, costs: Sequence[Objective | Residual], equalities: Sequence[Equality],
             inequalities: Sequence[Inequality], bounds: Sequence[Bound] = ()) -> QPProblem:
    """Sum the costs over x ∈ ℝⁿ, stack the constraints (rows in the order given) and write
    the bounds at their blocks (a later bound on the same variable replaces an earlier one)."""
    H, g = sum_costs(n, costs)
    A, b = _stack(n, equalities, 1)
    C, l, u = _stack(n, inequalities, 2)
    lb, ub = np.full(n, -INF), np.full(n, INF)
    for bound in bounds:
        lb[bound.at], ub[bound.at] = bound.l, bound.u
    return QPProblem(H, g, A, b, C, l, u, lb, ub)


def sum_costs(n: int, costs: Sequence[Objective | Residual]) -> tuple[np.ndarray, np.ndarray]:
    """(H, g) of ½ xᵀ H x + gᵀ x = Σ costs; the residuals on one block are summed together."""
    H, g = np.zeros((n, n)), np.zeros(n)
    residuals: dict[tuple, list[Residual]] = {}
    for cost in costs:
        if isinstance(cost, Residual):
            residuals.setdefault(cost.at.indices(n), []).append(cost)
        else:
            add_objective(H, g, cost)
    for group in residuals.values():
        add_residuals(H, g, group)
    return H, g


def add_objective(H: np.ndarray, g: np.ndarray, obj: Objective) -> None:
    """H[at, at] += obj.H, g[at] += obj.c (in place)."""
    if obj.H.ndim == 1:
        start, stop, _ = obj.at.indices(len(g))
        n1 = len(g) + 1
        H.reshape(-1)[start * n1:stop * n1:n1] += obj.H  # the diagonal of H[at, at], as a view
    else:
        H[obj.at, obj.at] += obj.H
    g[obj.at] += obj.c


def add_residuals(H: np.ndarray, g: np.ndarray, group: Sequence[Residual]) -> None:
    """Σ Jᵢᵀ Wᵢ Jᵢ and −Σ Jᵢᵀ Wᵢ rᵢ of residuals on one block, in one product of the stacked
    rows J = [J₁; J₂; …] (in place)."""
    at = group[0].at
    if len(group) == 1:
        J, r, w = group[0][:3]
    else:
        J = np.concatenate([res.J for res in group])
        r = np.concatenate([res.r for res in group])
        w = np.concatenate([res.w for res in group])
    WJ = J * w[:, None]
    H[at, at] += J.T @ WJ
    g[at] -= WJ.T @ r


def _stack(n: int, pieces: Sequence[Equality] | Sequence[Inequality], vectors: int) -> tuple[np.ndarray, ...]:
    """Matrix rows written at each piece's column block, its `vectors` vectors (b; or l, u)
    concatenated; no pieces: no rows."""
    sizes = [len(p[1]) for p in pieces]
    matrix = np.zeros((sum(sizes), n))
    start = 0
    for p, size in zip(pieces, sizes):
        matrix[start:start + size, p.at] = p[0]
        start += size
    if not pieces:
        return (matrix, *[np.zeros(0)] * vectors)
    return (matrix, *[np.concatenate([p[1 + i] for p in pieces]) for i in range(vectors)])
