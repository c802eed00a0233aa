"""What the nodes share (nao_cpg.nodes.common): parameter checks and the throttle on bad-input logs."""
import math

import pytest

from nao_cpg.nodes.common import LogThrottle, number


@pytest.mark.parametrize("value, ok", [(0.0, True), (0.01, True), (100.0, True), (1e-9, False), (-1.0, False),
                                       (math.nan, False), (math.inf, False), (101.0, False)])
def test_number_check_with_zero_as_the_off_value(value, ok):
    reason = number(0.01, 100.0, zero=True)(value)
    assert (reason is None) is ok, reason
    if not ok:
        assert reason == "must be 0 or a finite number in [0.01, 100]"


def test_number_check_open_below():
    check = number(0.0, 60.0, lo_open=True)
    assert check(0.0) == "must be a finite number in (0, 60]" and check(60.0) is None


def test_log_throttle_repeats_a_reason_once_per_period_and_caps_all_lines():
    throttle = LogThrottle(period_s=5.0, burst=3)
    assert throttle.allow("unknown joint", now=0.0) == 0
    assert all(throttle.allow("unknown joint", now=0.01 * k) is None for k in range(1, 100))
    assert throttle.allow("NaN", now=1.0) == 99  # another mistake is logged at once, with the count left out
    assert throttle.allow("too few", now=1.1) == 0
    assert throttle.allow("too many", now=1.2) is None  # the burst of 3 lines in 5 s is used up
    assert throttle.allow("unknown joint", now=5.5) == 1  # the period is over
