"""The product's main job at full size: P01 walking, N = 100, the paper's preset, from the shipped guess.

Measured on this machine: converged in 277 iterations (about 43 s alone on one core), objective
11.3552 (201–287 iterations from five starts perturbed by 1e-4, always 11.35495). The accuracy
bounds below are those of that solution with a margin, so a change that makes the result worse
fails; the paper's Table 1 column and where this solution stands against it are in
benchmarks/README.md.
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
    assert c.iterations < 350
    assert c.objective < 11.37  # the best optimum found by any setting is 11.3542
    assert set(c.terms) == {"track_acc", "track_gyro", "effort", "reg"}
    assert 1.0 < sol.speed_m_s < 1.35  # the measured speed is 1.29 m/s; the estimate comes out lower
    for side in ("right", "left"):
        assert 55 < sol.phases[side]["stance_pct"] < 68
    for name, (rho, rmsd) in BOUNDS.items():
        v = sol.validation[name]
        assert v["rho"] >= rho and v["rmsd"] <= rmsd, (name, v["rho"], v["rmsd"])
