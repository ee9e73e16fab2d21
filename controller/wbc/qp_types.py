"""The QP as values: objectives, constraints, and the plain assembler that sums them.

Decision variables x = [q̈ (nv), f (3 per sole corner, world frame)]. Each task contributes
an `Objective` over the whole x; constraints are `Equality` (A x = b) and `Inequality`
(l ≤ C x ≤ u) values; `assemble` stacks them into a `QPProblem` that tests can inspect and
the solver solves (DESIGN §5, STYLE "The QP as values").
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np

INF = 1e20  # proxsuite's "no bound"


class Objective(NamedTuple):
    """½ xᵀ H x + cᵀ x over the QP variables."""

    H: np.ndarray
    c: np.ndarray


class Equality(NamedTuple):
    """A x = b."""

    A: np.ndarray
    b: np.ndarray


class Inequality(NamedTuple):
    """l ≤ C x ≤ u (rows with l = u are equalities that can be switched off with ±INF)."""

    C: np.ndarray
    l: np.ndarray
    u: np.ndarray


class Bounds(NamedTuple):
    """lb ≤ x ≤ ub, element-wise."""

    lb: np.ndarray
    ub: np.ndarray


class QPProblem(NamedTuple):
    """min ½ xᵀ H x + gᵀ x  s.t.  A x = b,  l ≤ C x ≤ u,  lb ≤ x ≤ ub (None: no bounds)."""

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    l: np.ndarray
    u: np.ndarray
    lb: np.ndarray
    ub: np.ndarray


def least_squares(J: np.ndarray, r: np.ndarray, weight: float | np.ndarray) -> Objective:
    """min ½ ‖J x − r‖²_W as an Objective: H = Jᵀ W J, c = −Jᵀ W r (W diagonal)."""
    W = np.asarray(weight, dtype=float)
    WJ = J * W[:, None] if W.ndim else J * W
    return Objective(J.T @ WJ, -(WJ.T @ r))


def assemble(objectives: Sequence[Objective], equalities: Sequence[Equality],
             inequalities: Sequence[Inequality], bounds: Bounds | None = None) -> QPProblem:
    """Sum the objectives and stack the constraints."""
    H = objectives[0].H.copy()
    g = objectives[0].c.copy()
    for obj in objectives[1:]:
        H += obj.H
        g += obj.c
    A = np.vstack([e.A for e in equalities])
    b = np.concatenate([e.b for e in equalities])
    C = np.vstack([i.C for i in inequalities])
    l = np.concatenate([i.l for i in inequalities])
    u = np.concatenate([i.u for i in inequalities])
    lb, ub = (bounds.lb, bounds.ub) if bounds is not None else (None, None)
    return QPProblem(H, g, A, b, C, l, u, lb, ub)


def objective_value(obj: Objective, x: np.ndarray) -> float:
    return float(0.5 * x @ obj.H @ x + obj.c @ x)
