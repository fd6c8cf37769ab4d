"""The product's main job at full size: P01 walking, N = 100, the paper's preset, from the shipped guess.

Measured (session 10, an Intel Xeon): converged in 134 iterations (7.3 s alone on one core), objective
11.354183 (133–220 iterations from ten starts perturbed by 1e-4, at 11.353685–11.354183; the best found
by any setting is 11.353685; the iteration count of one path is chaotic, hence the wide bound). The
accuracy bounds below hold for these optima and session 4's (11.35495) with a margin, so a change
that makes the result worse fails; the paper's Table 1 column and where these solutions stand
against it are in benchmarks/README.md.
"""

from importlib.resources import files

import pytest

from solver import SolveConfig, solve
from solver.trials import read_trial

pytestmark = pytest.mark.slow

# variable: (minimum rho, maximum RMSD) — RMSD in deg, %BW·BH, %BW
BOUNDS = {
    "angle_hip_r": (0.99, 4.0), "angle_knee_r": (0.98, 5.5), "angle_ankle_r": (0.90, 7.0),
    "moment_hip_r": (0.35, 2.0), "moment_knee_r": (0.80, 1.8), "moment_ankle_r": (0.93, 1.6),
    "grf_x_r": (0.93, 6.0), "grf_y_r": (0.96, 8.5),
}


def test_p01_walking_full_size():
    target, _ = read_trial(files("solver.trials").joinpath("data/P01_normwalking.mat"))
    sol = solve(target, SolveConfig(nodes=100))
    c = sol.convergence
    assert c.success, c.status
    assert c.iterations < 450
    assert c.objective < 11.37  # the best optimum found by any setting is 11.353685
    assert set(c.terms) == {"track_acc", "track_gyro", "effort", "reg"}
    assert 1.0 < sol.speed_m_s < 1.35  # the measured speed is 1.29 m/s; the estimate comes out lower
    for side in ("right", "left"):
        assert 55 < sol.phases[side]["stance_pct"] < 68
    for name, (rho, rmsd) in BOUNDS.items():
        v = sol.validation[name]
        assert v["rho"] >= rho and v["rmsd"] <= rmsd, (name, v["rho"], v["rmsd"])
