"""Clock times: h:mm durations and wall-clock times from an ISO 8601 start."""

from __future__ import annotations

import re

import pytest
from helpers import rejects

from evrp_eps.problem.clock import clock_text, duration_text, parse_start_time, start_text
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


def test_regression_the_seconds_of_a_start_time_count():
    # 04:00:59 plus a 9 min 17 s drive is 04:10:16: the sheets said 04:09 (the
    # start's seconds were dropped before adding)
    assert clock_text("2026-12-16T04:00:59+09:00", (9 * 60 + 17) / 3600) == "04:10"
    assert clock_text("2026-12-16T04:00:29+09:00", 0.0) == "04:00"
    assert start_text("2026-12-16T04:00:59+09:00") == "2026-12-16 04:00:59 UTC+09:00"
    assert start_text("2026-12-16T04:00+09:00") == "2026-12-16 04:00 UTC+09:00"


@pytest.mark.parametrize("text, hint", [
    ("2026-12-16", "2026-12-16T00:00+09:00 or 2026-12-16T00:00Z"),
    ("2026-12-16T04:00", "2026-12-16T04:00+09:00 or 2026-12-16T04:00Z")])
def test_regression_the_hint_for_a_missing_zone_is_a_valid_time(text, hint):
    # for a bare date it suggested 2026-12-16+09:00, itself refused
    with pytest.raises(ValueError, match=re.escape(hint)) as info:
        parse_start_time(text)
    for suggestion in str(info.value).split("e.g. ")[1].split(" or "):
        assert parse_start_time(suggestion).tzinfo is not None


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
