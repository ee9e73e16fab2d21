"""proxsuite dense QP, built once and warm-started every tick (the single adapter for proxsuite).

A warm-started solve has been seen to report "primal infeasible" on a problem a cold solve
solves (DESIGN §5), so a failed warm solve is retried cold before giving up with `QPFailed`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
import proxsuite

from controller.wbc.qp_types import QPProblem

_Output = proxsuite.proxqp.QPSolverOutput
_Guess = proxsuite.proxqp.InitialGuess


class QPStatus(IntEnum):
    """Matches controller_status_t.qp_status."""

    SOLVED = 0
    SOLVED_COLD = 1  # warm start failed, cold re-solve succeeded
    FAILED_HOLD = 2  # every solve failed; the controller holds the last torques for a tick
    FAILED_DAMPING = 3  # failed again; the controller commands damping
    SOLVED_RELAXED = 4  # warm and cold failed; solved with the joint-limit bounds relaxed to contain q̈ = 0


class QPFailed(RuntimeError):
    """Neither the warm-started nor the cold solve produced a usable solution."""


@dataclass(frozen=True)
class SolverSettings:
    eps_abs: float = 1e-5
    max_iter: int = 60  # cap on proxsuite's outer iterations: a tick must end on time
    # cap on the inner iterations of each outer one. Normal solves use a few (results identical
    # to proxsuite's default of 1500); it bounds a failing solve to ~5 ms instead of ~0.2 s.
    max_iter_in: int = 20
    max_primal_residual: float = 1e-3  # accept an iteration-capped result below this
    # proxsuite's test for a primal infeasibility certificate (its default: 1e-4). At the default
    # it declared double-support problems of a 1.4 m/s walk infeasible at primal residuals of
    # 1e-5..5e-4, problems that solve to 1e-7 with this: every such tick was a held or damped
    # command. A truly infeasible problem now ends at max_iter instead, and still raises.
    eps_primal_inf: float = 1e-9


@dataclass
class QPSolution:
    x: np.ndarray
    status: QPStatus
    iterations: int
    solve_time_ms: float


class WarmStartedQP:
    """Fixed-size dense QP: init on the first problem, update + warm start afterwards.

    A cold solve (the first one, and the retry after a failed warm solve) starts from the
    equality-constrained initial guess: starting from x = 0 instead makes proxsuite report
    "primal infeasible" on about 2 % of this controller's problems that it otherwise solves.
    """

    def __init__(self, n: int, n_eq: int, n_in: int, settings: SolverSettings = SolverSettings()):
        self.settings = settings
        self.shape = (n, n_eq, n_in)
        self.qp = self._new_qp()
        self.initialised = False

    def _new_qp(self):
        qp = proxsuite.proxqp.dense.QP(*self.shape, True)  # with box constraints lb ≤ x ≤ ub
        qp.settings.eps_abs = self.settings.eps_abs
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = self.settings.max_iter
        qp.settings.max_iter_in = self.settings.max_iter_in
        qp.settings.eps_primal_inf = self.settings.eps_primal_inf
        qp.settings.verbose = False
        qp.settings.initial_guess = _Guess.EQUALITY_CONSTRAINED_INITIAL_GUESS
        return qp

    def solve(self, problem: QPProblem) -> QPSolution:
        """Warm-started if the last solve succeeded, else (or if the warm solve fails) cold."""
        start = time.perf_counter()
        status = QPStatus.SOLVED
        x = None
        if self.initialised:
            self.qp.update(*problem)
            self.qp.solve()
            x = self._usable_x()
            status = QPStatus.SOLVED if x is not None else QPStatus.SOLVED_COLD
        if x is None:
            x = self._solve_cold(problem)
        elapsed_ms = (time.perf_counter() - start) * 1e3
        return QPSolution(x, status, int(self.qp.results.info.iter), elapsed_ms)

    def _solve_cold(self, p: QPProblem) -> np.ndarray:
        """A fresh QP from the equality-constrained guess; raises QPFailed if that fails too."""
        self.qp = self._new_qp()
        self.qp.init(*p)
        self.qp.solve()
        x = self._usable_x()
        if x is None:
            self.initialised = False
            raise QPFailed(f"proxsuite: {self.qp.results.info.status.name}, "
                           f"primal residual {self.qp.results.info.pri_res:.2e}")
        self.qp.settings.initial_guess = _Guess.WARM_START_WITH_PREVIOUS_RESULT
        self.initialised = True
        return x

    def _usable_x(self) -> np.ndarray | None:
        """A copy of the solution if it is finite and solved (or iteration-capped with a primal
        residual below max_primal_residual), else None."""
        results = self.qp.results
        x = results.x.copy()
        if not np.isfinite(x).all():
            return None
        info = results.info
        status = info.status
        if status == _Output.PROXQP_SOLVED or (
                status == _Output.PROXQP_MAX_ITER_REACHED and info.pri_res < self.settings.max_primal_residual):
            return x
        return None
