"""A scripted course for the steered walker (nao_cpg.stages.course): legs parsed from the command
line with a clear error, what each leg walked read from the ticks, and the x–y path drawn."""
import math

import numpy as np
import pytest
from matplotlib import image

from nao_cpg.stages import InputError
from nao_cpg.stages.course import Leg, boundaries, leg_results, parse_course, path_figure


def test_a_course_is_legs_of_vx_wz_seconds():
    assert parse_course(["0.08,0,10", "0.08,0.3,5.24"]) == [Leg(0.08, 0.0, 10.0), Leg(0.08, 0.3, 5.24)]
    assert boundaries(parse_course(["0.1,0,2", "0,0.2,3"])) == [2.0, 5.0]
    for bad, words in (("0.08,0.3", "0.08,0.3"), ("fast,0,1", "fast,0,1"), ("0.1,0,-1", "seconds")):
        with pytest.raises(InputError, match=words):
            parse_course([bad])
    with pytest.raises(InputError, match="at least one leg"):
        parse_course([])


def _ticks():
    """2 s straight at 0.1 m/s, then 2 s turning left at 0.5 rad/s at 0.1 m/s (100 Hz)."""
    t = np.arange(401) * 0.01
    yaw = np.where(t <= 2.0, 0.0, 0.5 * (t - 2.0))
    dt = np.diff(t, prepend=0.0)
    x, y = np.cumsum(0.1 * np.cos(yaw) * dt), np.cumsum(0.1 * np.sin(yaw) * dt)
    return t + 7.0, np.c_[x, y, yaw]


def test_each_leg_is_measured_from_its_own_ticks():
    t, pose = _ticks()
    straight, turn = leg_results(t, pose, parse_course(["0.1,0,2", "0.1,0.5,2"]))
    assert straight["speed_m_s"] == pytest.approx(0.1, rel=0.01) and straight["turned_deg"] == pytest.approx(0.0)
    assert turn["turn_rate"] == pytest.approx(0.5, rel=0.01)
    assert turn["turned_deg"] == pytest.approx(math.degrees(1.0), rel=0.01)
    assert turn["speed_m_s"] < 0.1  # the chord of an arc


def test_the_path_is_drawn(tmp_path):
    t, pose = _ticks()
    png = path_figure(t, pose, parse_course(["0.1,0,2", "0.1,0.5,2"]), tmp_path / "f" / "path.png", "path")
    pixels = image.imread(png)
    assert pixels.ndim == 3 and min(pixels.shape[:2]) > 200 and pixels.std() > 0.05
