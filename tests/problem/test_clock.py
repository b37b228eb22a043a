"""Clock times: h:mm durations and wall-clock times from an ISO 8601 start."""

from __future__ import annotations

import pytest
from helpers import rejects

from evrp_eps.problem.clock import clock_text, duration_text, parse_start_time
from evrp_eps.problem.io import from_dict, to_dict


def test_durations_are_h_mm():
    assert [duration_text(h) for h in (0, 0.5, 1.5, 1 / 6, 25.999)] == [
        "0:00", "0:30", "1:30", "0:10", "26:00"]


def test_wall_clock_times_count_days_past_the_start():
    assert clock_text("", 3.25) == "3:15"
    assert clock_text("2026-12-16T22:30+09:00", 1.0) == "23:30"
    assert clock_text("2026-12-16T22:30+09:00", 2.0) == "00:30 +1d"
    assert clock_text("2026-12-16T22:30Z", 26.0, days=False) == "00:30"


@pytest.mark.parametrize("text, match", [("2026-12-16T22:30", "has no zone"),
                                         ("tonight", "is not an ISO 8601 time")])
def test_a_start_time_needs_a_zone(text, match):
    with pytest.raises(ValueError, match=match):
        parse_start_time(text)


def test_instances_keep_their_start_time(tiny):
    d = tiny.replace(start_time="2026-12-16T04:00+09:00")
    raw = to_dict(d)
    assert raw["start_time"] == "2026-12-16T04:00+09:00" and list(raw)[3] == "start_time"
    assert from_dict(raw).start_time == d.start_time
    rejects(lambda: from_dict({**raw, "start_time": "04:00 tomorrow"}),
            "instance: field 'start_time' = '04:00 tomorrow' is not an ISO 8601 time")
    rejects(lambda: from_dict({**raw, "start_time": 4}), "field 'start_time' = 4 must be a string")
    # regression: the report's wall clock overflowed (OverflowError traceback)
    late = d.replace(start_time="9999-12-30T00:00Z")  # (valid for 12 h)
    rejects(lambda: late.with_horizon(48.0), "the horizon of 48 h from then passes the year 9999")
