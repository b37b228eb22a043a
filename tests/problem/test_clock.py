"""Clock times: h:mm durations and wall-clock times from an ISO 8601 start."""

from __future__ import annotations

import re

import pytest
from helpers import rejects

from evrp_eps.problem.clock import (clock_text, duration_text, parse_plan_time,
                                   parse_start_time, start_text)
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


START = "2026-12-16T22:30+09:00"


@pytest.mark.parametrize("text, start, hours", [
    ("3.5", "", 3.5), (" 2 ", START, 2.0), ("3:30", "", 3.5), ("27:06", "", 27.1),
    ("23:00", START, 0.5), ("22:30", START, 0.0), ("01:15", START, 2.75),  # next day
    ("01:15 +1d", START, 2.75), ("23:00 +1d", START, 24.5),
    ("2026-12-17T00:00+09:00", START, 1.5), ("2026-12-16T14:30Z", START, 1.0)])
def test_plan_times_are_read_as_schedules_print_them(text, start, hours):
    assert parse_plan_time(text, start) == pytest.approx(hours)
    if ":" in text and "T" not in text:  # and they print back the same way
        assert clock_text(start, hours, days="+" in text) == text.strip()


@pytest.mark.parametrize("text, start, match", [
    ("3h", "", r"'3h' is not a time: give hours, e.g. 3.5, or h:mm since the start"),
    ("3:75", "", "'3:75' is not a time"), ("inf", "", "'inf' is not a time"),
    ("1:00 +1d", "", r"'\+1d' needs a plan with a start time"),
    ("25:00", START, r"HH:MM is a wall-clock time \(00:00-23:59\); for hours since the "
                     r"start give a number, e.g. 25"),
    ("noon", START, "as the schedules print it, e.g. 14:30 or 02:00 \\+1d"),
    ("2026-12-17T00:00", START, "has no zone")])
def test_bad_plan_times_are_named(text, start, match):
    with pytest.raises(ValueError, match=match):
        parse_plan_time(text, start)
