"""Clock times of a plan: hours on the plan's clock as h:mm, or as wall-clock times
when the instance has a start time (ISO 8601 with a zone, e.g. 2026-12-16T04:00+09:00)."""

from __future__ import annotations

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


def start_text(start_time: str) -> str:
    """The start time for a reader, e.g. '2026-12-16 04:00 UTC+09:00'."""
    start = parse_start_time(start_time)
    seconds = ":%S" if start.second or start.microsecond else ""
    return start.strftime(f"%Y-%m-%d %H:%M{seconds} ") + (start.tzname() or "")


__all__ = ["clock_text", "date_text", "day_of", "duration_text", "parse_start_time",
           "start_text"]
