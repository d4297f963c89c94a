"""What cannot be flown is refused before anything is allocated, and a step that will not
fit the control period is warned of, in the command line's words."""

from __future__ import annotations

import re
import warnings

import pytest

import quadmppi

TOO_LONG = "is 20000000000 steps at dt 0.05 s; at most 1000000 steps (50000 s) can be flown"


def test_a_flight_too_long_to_hold_is_a_value_error_naming_the_limit():
    with pytest.raises(ValueError) as e:
        quadmppi.fly("circle", duration=1e9)
    assert str(e.value) == f"duration 1000000000 s {TOO_LONG}"
    # From a config, the key is named, as a scenario file's is; a controller refuses it too.
    with pytest.raises(ValueError) as e:
        quadmppi.fly(config={"duration_s": 1e9})
    assert str(e.value) == f"config: duration_s = 1000000000 s {TOO_LONG}"
    with pytest.raises(ValueError) as e:
        quadmppi.Controller(config={"duration_s": 1e9})
    assert str(e.value) == f"config: duration_s = 1000000000 s {TOO_LONG}"


def test_a_cpu_step_far_over_the_control_period_is_warned_of():
    # K = 2^24 takes a third of a second a step even at 10^9 sample-steps/s: seven control
    # periods. Building the controller calibrates at K = 16384 and flies nothing.
    with pytest.warns(RuntimeWarning) as record:
        c = quadmppi.Controller("circle", backend="cpu", samples=1 << 24)
    assert c.samples == 1 << 24
    messages = [str(w.message) for w in record]
    assert any(
        re.fullmatch(
            r"samples: 16777216 samples of horizon 20: a control step is estimated at \d+ ms on "
            r"the CPU backend \([\d.]+ ms measured at K = 16384, scaled to K\), over the 50 ms "
            r"control period; the flight will run about \d+(\.\d)? times slower than real time",
            m,
        )
        for m in messages
    ), messages
    # The paper's K = 500 is not calibrated and warns of nothing.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        quadmppi.Controller("circle", backend="cpu")
