"""Clock times of a plan: hours on the plan's clock as h:mm, or as wall-clock times
when the instance has a start time (ISO 8601 with a zone, e.g. 2026-12-16T04:00+09:00)."""

from __future__ import annotations

import math
import re
from datetime import datetime, timedelta


def parse_start_time(text: str) -> datetime:
    """The start time in ``text`` (ISO 8601 with a zone offset); ValueError naming it."""
    try:
        when = datetime.fromisoformat(text)
    except (TypeError, ValueError):
        raise ValueError(f"{text!r} is not an ISO 8601 time, e.g. "
                         "2026-12-16T04:00+09:00") from None
    if when.tzinfo is None:
        full = text if "T" in text or " " in text.strip() else f"{text}T00:00"
        raise ValueError(f"{text!r} has no zone; add one, e.g. {full}+09:00 or {full}Z")
    return when


def duration_text(hours: float) -> str:
    """``hours`` as h:mm (minutes rounded), e.g. 1.5 -> '1:30'."""
    minutes = int(round(hours * 60))
    sign = "-" if minutes < 0 else ""
    minutes = abs(minutes)
    return f"{sign}{minutes // 60:d}:{minutes % 60:02d}"


def clock_text(start_time: str, hours: float, days: bool = True) -> str:
    """The time ``hours`` after the plan's start: HH:MM on the wall clock (with
    '+1d' etc. past midnight of the start's day, unless ``days`` is False) when
    ``start_time`` is set, else h:mm since the start."""
    if not start_time:
        return duration_text(hours)
    when = _at(start_time, hours)
    n = day_of(start_time, hours)
    return when.strftime("%H:%M") + (f" +{n}d" if n and days else "")


def day_of(start_time: str, hours: float) -> int:
    """Days past the start's calendar day at ``hours`` (0 without a start time)."""
    if not start_time:
        return 0
    return (_at(start_time, hours).date() - parse_start_time(start_time).date()).days


def date_text(start_time: str, hours: float) -> str:
    """The calendar date ``hours`` after the start, e.g. '2026-12-17'."""
    return _at(start_time, hours).strftime("%Y-%m-%d")


def _at(start_time: str, hours: float) -> datetime:
    """The wall-clock time ``hours`` after the start, to the nearest minute (as
    :func:`duration_text` rounds; a start with seconds counts them)."""
    when = parse_start_time(start_time) + timedelta(hours=hours)
    return (when + timedelta(seconds=30)).replace(second=0, microsecond=0)


_CLOCK = re.compile(r"^(\d{1,3}):([0-5]\d)(?:\s*\+(\d+)d)?$")


def parse_plan_time(text: str, start_time: str = "") -> float:
    """Hours on the plan's clock written as a user would: a number of hours ('3.5'),
    or a time as schedules print it, h:mm since the start ('3:30') when
    ``start_time`` is empty, else the wall-clock HH:MM ('14:30', the first such
    time at or after the start; '02:00 +1d' on the day after the start's day) or an
    ISO 8601 time with a zone. ValueError naming ``text`` otherwise."""
    text = str(text).strip()
    try:
        hours = float(text)
    except ValueError:
        pass
    else:
        if not math.isfinite(hours):
            raise ValueError(f"{text!r} is not a time: give hours, e.g. 3.5")
        return hours
    match = _CLOCK.match(text)
    if match is None:
        if start_time and ("T" in text or "-" in text):
            when = parse_start_time(text)  # (its message names the text)
            return (when - parse_start_time(start_time)).total_seconds() / 3600
        example = ("hours since the start, e.g. 3.5, or a clock time as the schedules "
                   "print it, e.g. 14:30 or 02:00 +1d") if start_time else \
            "hours, e.g. 3.5, or h:mm since the start, e.g. 3:30"
        raise ValueError(f"{text!r} is not a time: give {example}")
    h, m, days = int(match[1]), int(match[2]), match[3]
    if not start_time:
        if days is not None:
            raise ValueError(f"{text!r}: '+{days}d' needs a plan with a start time; give "
                             "h:mm since the start, e.g. 27:30")
        return h + m / 60
    if h > 23:
        raise ValueError(f"{text!r}: the plan has a start time, so HH:MM is a wall-clock "
                         f"time (00:00-23:59); for hours since the start give a number, "
                         f"e.g. {h + m / 60:g}")
    start = parse_start_time(start_time)
    when = start.replace(hour=h, minute=m, second=0, microsecond=0)
    if days is not None:
        when += timedelta(days=int(days))
    elif when < start.replace(second=0, microsecond=0):
        when += timedelta(days=1)  # the first such time at or after the start
    return (when - start).total_seconds() / 3600


def start_text(start_time: str) -> str:
    """The start time for a reader, e.g. '2026-12-16 04:00 UTC+09:00'."""
    start = parse_start_time(start_time)
    seconds = ":%S" if start.second or start.microsecond else ""
    return start.strftime(f"%Y-%m-%d %H:%M{seconds} ") + (start.tzname() or "")


__all__ = ["clock_text", "date_text", "day_of", "duration_text", "parse_plan_time",
           "parse_start_time", "start_text"]
