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
    FAILED_HOLD = 2  # both failed; the controller holds the last torques for a tick
    FAILED_DAMPING = 3  # failed again; the controller commands damping


class QPFailed(RuntimeError):
    """Neither the warm-started nor the cold solve produced a usable solution."""


@dataclass(frozen=True)
class SolverSettings:
    eps_abs: float = 1e-5
    max_iter: int = 60  # cap: a tick must end on time
    max_primal_residual: float = 1e-3  # accept an iteration-capped result below this


@dataclass
class QPSolution:
    x: np.ndarray
    status: QPStatus
    iterations: int
    solve_time_ms: float


class WarmStartedQP:
    """Fixed-size dense QP: init on the first problem, update + warm start afterwards."""

    def __init__(self, n: int, n_eq: int, n_in: int, settings: SolverSettings = SolverSettings()):
        self.settings = settings
        self.shape = (n, n_eq, n_in)
        self.qp = self._new_qp()
        self.initialised = False

    def _new_qp(self):
        qp = proxsuite.proxqp.dense.QP(*self.shape)
        qp.settings.eps_abs = self.settings.eps_abs
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = self.settings.max_iter
        qp.settings.verbose = False
        qp.settings.initial_guess = _Guess.WARM_START_WITH_PREVIOUS_RESULT
        return qp

    def solve(self, problem: QPProblem) -> QPSolution:
        start = time.perf_counter()
        warm = self.initialised
        if warm:
            self.qp.update(problem.H, problem.g, problem.A, problem.b, problem.C, problem.l, problem.u)
        else:
            self._init(problem)
        self.qp.solve()
        status = QPStatus.SOLVED
        if not self._usable():
            self.qp = self._new_qp()
            self._init(problem)
            self.qp.settings.initial_guess = _Guess.NO_INITIAL_GUESS
            self.qp.solve()
            self.qp.settings.initial_guess = _Guess.WARM_START_WITH_PREVIOUS_RESULT
            status = QPStatus.SOLVED_COLD if warm else QPStatus.SOLVED
            if not self._usable():
                self.initialised = False
                raise QPFailed(f"proxsuite: {self.qp.results.info.status.name}, "
                               f"primal residual {self.qp.results.info.pri_res:.2e}")
        elapsed_ms = (time.perf_counter() - start) * 1e3
        return QPSolution(self.qp.results.x.copy(), status, int(self.qp.results.info.iter), elapsed_ms)

    def _init(self, p: QPProblem) -> None:
        self.qp.init(p.H, p.g, p.A, p.b, p.C, p.l, p.u)
        self.initialised = True

    def _usable(self) -> bool:
        info = self.qp.results.info
        if not np.all(np.isfinite(self.qp.results.x)):
            return False
        if info.status == _Output.PROXQP_SOLVED:
            return True
        return info.status == _Output.PROXQP_MAX_ITER_REACHED and info.pri_res < self.settings.max_primal_residual
