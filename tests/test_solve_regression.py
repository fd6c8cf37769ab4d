"""Small real solves of P01 whose iteration counts must stay under bounds set from the benchmark
(iterations, not seconds: a noisy machine cannot fail it)."""

import statistics
from importlib.resources import files

import numpy as np
import pytest

from solver import SolveConfig, solve
from solver.guess import shipped_guess
from solver.solve import adapt_guess, perturbed
from solver.trials import read_trial

# The iteration count of this problem is chaotic in rounding-level changes, and the BLAS picks its kernels
# by CPU, so one path is a poor bound. At N = 20, 16 starts perturbed by 1e-4 (`python benchmarks/solve.py
# --nodes 20 --repeats 16 --jitter 1e-4`, one machine) took 132–332 iterations (median 178) before the μ
# oracle's centrality term (SolveConfig.mu_centrality) and 144–321 (median 176) with it; the unperturbed
# start of the old default took 221 on an AMD EPYC and 227 on an Intel Xeon. So the check is the median
# over five starts, which crosses the bound only if three of them do (about 0.2 % of the time, by the 16
# measured with the default), while a formulation that converges markedly worse (session 3's exact
# Hessian: median 245 from five starts, up to 278) fails it about half of the time. Single paths get the
# wide bound. Since the constraint block's regularisation and the periodicity rows' gain (session 9),
# 16 such starts took 66–226 iterations (median 123), and most reach a lower optimum than before.
MEDIAN_ITERATIONS_N20 = 250
MAX_ITERATIONS_N20 = 450
JITTER = 1e-4


@pytest.fixture(scope="module")
def p01():
    target, _ = read_trial(files("solver.trials").joinpath("data/P01_normwalking.mat"))
    return target


@pytest.fixture(scope="module")
def small_solves(p01):
    """The shipped guess's path (with its progress reports) and four perturbed starts, at N = 20."""
    config = SolveConfig(nodes=20)
    progress = []
    first = solve(p01, config, progress=progress.append)
    walking, height = shipped_guess("walking")
    guess = adapt_guess(walking, height, p01, config.nodes)
    others = [solve(p01, config, initial_guess=perturbed(guess, np.random.default_rng(seed), JITTER))
              for seed in range(1, 5)]
    return first, progress, others


def test_small_solve_converges_within_the_iteration_budget(small_solves):
    sol, progress, _ = small_solves
    c = sol.convergence
    assert c.success, c.status
    assert c.iterations <= MAX_ITERATIONS_N20, f"{c.iterations} iterations (bound {MAX_ITERATIONS_N20})"
    assert len(progress) >= c.iterations  # the callback saw every iteration
    assert progress[-1].constraint_violation < 1e-3
    # the dual infeasibility is computed when read (after the solve here) at that iteration's point:
    # the last one is IPOPT's own final figure
    assert progress[-1].dual_infeasibility == pytest.approx(c.dual_infeasibility, rel=1e-6)
    assert progress[0].dual_infeasibility > 100 * progress[-1].dual_infeasibility
    assert c.constraint_violation <= SolveConfig().constr_viol_tol
    assert 1.0 < sol.speed_m_s < 1.5
    assert sol.validation["angle_knee_r"]["rho"] > 0.95


def test_median_iterations_over_five_starts_stay_under_the_bound(small_solves):
    first, _, others = small_solves
    runs = [first, *others]
    assert all(s.convergence.success for s in runs), [s.convergence.status for s in runs]
    counts = sorted(s.convergence.iterations for s in runs)
    assert max(counts) <= MAX_ITERATIONS_N20, counts
    assert statistics.median(counts) <= MEDIAN_ITERATIONS_N20, f"{counts} (median bound {MEDIAN_ITERATIONS_N20})"
    # N = 20 has several local optima: 15.2724 and 15.2728 (14 of the 16 starts above), 15.4480 (2 of
    # 16), 15.4525 (every start before session 9) and 15.5655 (the unperturbed start now). Most starts
    # must reach one below 15.46, and none a worse one than those
    objectives = sorted(s.convergence.objective for s in runs)
    assert statistics.median(objectives) < 15.46, objectives
    assert max(objectives) < 15.6, objectives


def test_cancellation_stops_a_running_solve(p01):
    seen = []

    def stop_after_five():
        return len(seen) >= 5

    sol = solve(p01, SolveConfig(nodes=20), progress=seen.append, should_stop=stop_after_five)
    assert not sol.convergence.success
    assert sol.convergence.status == "User_Requested_Stop"
    assert sol.convergence.iterations <= 6
