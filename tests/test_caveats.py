"""What a result says to read with care (solver.caveats), on P01's real target and sensor subsets of it."""

from importlib.resources import files

import numpy as np
import pytest

from datafiles import load_json
from solver.caveats import caveats, unobserved_joints
from solver.solution import Solution
from solver.trials import read_trial

P01 = str(files("solver.trials").joinpath("data/P01_normwalking.mat"))


@pytest.fixture(scope="module")
def p01():
    return read_trial(P01)[0]


@pytest.fixture(scope="module")
def solved():
    """The series of a real converged N = 30 solve of P01 (tests/data)."""
    return load_json("result_P01_walking_N30.json")


def only(target, *segments):
    return target.model_copy(update={"signals": tuple(s for s in target.signals if s.segment in segments)})


def test_seven_sensors_and_a_plausible_gait_need_no_caveat(p01, solved):
    assert unobserved_joints(p01) == []
    assert caveats(p01, solved["series"], solved["speed_m_s"]) == []


def test_the_joints_a_sensor_subset_leaves_unmeasured(p01, solved):
    feet = only(p01, "foot_r", "foot_l")
    assert unobserved_joints(feet) == ["hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"]
    (c,) = caveats(feet, solved["series"], solved["speed_m_s"])
    assert c["code"] == "unobserved_segments"
    assert c["message"].startswith("No sensor on the pelvis, right thigh, right shank, left thigh, left shank: the "
                                   "right hip, right knee, right ankle, left hip, left knee, left ankle angles are")
    # the right leg and the pelvis: only the left leg's joints are inferred
    right = only(p01, "pelvis", "femur_r", "tibia_r", "foot_r")
    assert unobserved_joints(right) == ["hip_l", "knee_l", "ankle_l"]


def test_an_implausible_grf_peak_or_speed_is_named(p01, solved):
    series = dict(solved["series"])
    left = np.asarray(series["grf_y_l"]["values"])
    series["grf_y_l"] = {"unit": "BW", "values": (left * 2.4 / left.max()).tolist()}  # 2.4 BW walking
    codes = [c["code"] for c in caveats(p01, series, 1.2)]
    assert codes == ["implausible_grf_l"]
    assert "2.40 BW" in caveats(p01, series, 1.2)[0]["message"]
    running = p01.model_copy(update={"movement": "running"})
    assert caveats(running, series, 3.5) == []  # 2.4 BW is a running peak
    assert [c["code"] for c in caveats(p01, solved["series"], 3.1)] == ["implausible_speed"]
    assert [c["code"] for c in caveats(running, solved["series"], 1.1)] == ["implausible_speed"]


def test_caveats_are_saved_and_loaded_with_the_result(tmp_path, solved):
    sol = Solution.from_dict(solved)
    assert sol.caveats == []  # a result from before caveats existed
    sol.caveats = [{"code": "unobserved_segments", "message": "No sensor on pelvis"}]
    back = Solution.load(sol.save(tmp_path / "result.json"))
    assert back.caveats == sol.caveats
