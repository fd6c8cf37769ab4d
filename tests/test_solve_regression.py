"""A small real solve of P01 from the shipped guess, whose iteration count must stay under a bound set
from the benchmark (iterations, not seconds: a noisy machine cannot fail it)."""

from importlib.resources import files

import pytest

from solver import SolveConfig, solve
from solver.trials import read_trial

# `python benchmarks/solve.py --nodes 20 --repeats 1` measured 155 iterations with CasADi's bundled BLAS, and
# 137–215 (median 191) from five starts perturbed by 1e-4 (`--jitter 1e-4 --repeats 5`; the count is chaotic
# in rounding-level changes); with scipy-openblas under MUMPS (solver.blas, the default since session 4) the
# same start takes 221, and 16 starts 113–285 (median 198; the bundled BLAS 117–352, median 182):
# benchmarks/README.md. The bound sits above the median of either and catches a formulation that converges
# worse (the exact Hessian: median 245, up to 278); a harmless change of the path can still cross it.
MAX_ITERATIONS_N20 = 250


@pytest.fixture(scope="module")
def p01():
    target, _ = read_trial(files("solver.trials").joinpath("data/P01_normwalking.mat"))
    return target


def test_small_solve_converges_within_the_iteration_budget(p01):
    progress = []
    sol = solve(p01, SolveConfig(nodes=20), progress=progress.append)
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


def test_cancellation_stops_a_running_solve(p01):
    seen = []

    def stop_after_five():
        return len(seen) >= 5

    sol = solve(p01, SolveConfig(nodes=20), progress=seen.append, should_stop=stop_after_five)
    assert not sol.convergence.success
    assert sol.convergence.status == "User_Requested_Stop"
    assert sol.convergence.iterations <= 6
