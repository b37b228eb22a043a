"""Names on maps: drawn in a font that has their characters, else by id, warning once."""

from __future__ import annotations

import warnings

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from evrp_eps.plotting import plot_ev_batteries, plot_routes, plot_summary  # noqa: E402
from evrp_eps.plotting.fonts import MissingGlyphWarning, _default_font, font_for  # noqa: E402
from evrp_eps.problem import Builder, Params  # noqa: E402
from evrp_eps.solvers import solve  # noqa: E402

NO_FONT_HAS = "\U0001F9EA\U0001F9EB"  # (test tube, petri dish: in none of matplotlib's fonts)
ONLY_A_FALLBACK_HAS = "\u2900"  # (an arrow: in DejaVu Serif, not in DejaVu Sans)


def network(bs_name: str, cs_id: str = "depot", ev_name: str = "van"):
    b = Builder(Params(horizon_h=6))
    cs = b.add_charge_station(0, 0, rate_kw=50, id=cs_id)
    b.add_base_station(10, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=9.0,
                       id="bs-a", name=bs_name)
    b.add_base_station(0, 10, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=9.0,
                       id="bs-b", name="Zürich")
    b.add_ev(cs, name=ev_name)
    return solve(b.build(), "greedy")


def draw(result) -> tuple[list[str], list[str], list[warnings.WarningMessage]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ax = plot_routes(result)
        ax.figure.canvas.draw()  # where matplotlib warns of glyphs its fonts lack
    labels = [t.get_text() for t in ax.texts if t.get_text()]
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    plt.close(ax.figure)
    return labels, legend, caught


def test_latin_names_are_drawn_as_they_are():
    labels, legend, caught = draw(network("Genève"))
    assert labels == ["Genève", "Zürich", "depot"] and legend[-1] == "van"
    assert caught == []


def test_a_name_no_font_draws_is_labelled_by_id_with_one_warning():
    """Regression: such names drew as boxes, with a warning per character."""
    labels, legend, caught = draw(network(f"site {NO_FONT_HAS}", cs_id=f"cs {NO_FONT_HAS}",
                                          ev_name=f"ev {NO_FONT_HAS}"))
    assert labels == ["bs-a", "Zürich", "CS 0"]  # the CS's id is undrawable too
    assert legend[-1] == "ev0"
    assert [w.category for w in caught] == [MissingGlyphWarning]
    assert "no installed font" in str(caught[0].message)


def test_regression_ev_ids_no_font_draws_are_named_by_index_on_the_battery_figure():
    # regression: the EV-battery legend drew such ids as boxes, with matplotlib's own
    # warning per character ("Glyph 36554 missing from font(s) DejaVu Sans")
    b = Builder(Params(horizon_h=6))
    cs = b.add_charge_station(0, 0, rate_kw=50)
    b.add_base_station(10, 0, capacity_kwh=11.7, consumption_kw=1.5, initial_kwh=9.0)
    b.add_ev(cs, id=f"van {NO_FONT_HAS}")
    b.add_ev(cs, id="truck")
    result = solve(b.build(), "greedy")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ax = plot_ev_batteries(result)
        ax.figure.canvas.draw()
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["EV 0", "truck"]
    assert [w.category for w in caught] == [MissingGlyphWarning]
    plt.close(ax.figure)


def test_a_character_the_default_font_lacks_is_drawn_with_a_font_that_has_it():
    families, missing = font_for(f"a{ONLY_A_FALLBACK_HAS}")
    if families is None and missing:
        pytest.skip("no installed font has the character")
    assert missing == "" and families[0] == _default_font()[0] and len(families) == 2
    labels, _, caught = draw(network(f"a{ONLY_A_FALLBACK_HAS}"))
    assert labels[0] == f"a{ONLY_A_FALLBACK_HAS}"
    assert caught == []


def test_regression_dollar_signs_in_names_are_drawn_as_written():
    """Between two '$' matplotlib reads a formula: a site named 'Lot $5_$10' made
    every map, summary figure and report fail with a parser error."""
    labels, legend, caught = draw(network("Lot $5_$10", ev_name="$van$"))
    assert labels[0] == r"Lot \$5_\$10" and legend[-1] == r"\$van\$"
    fig, ax = plt.subplots()
    text = ax.text(0, 0, labels[0])
    assert text._preprocess_math(text.get_text()) == ("Lot $5_$10", False)  # no formula
    plt.close(fig)
    assert caught == []
    result = network("Lot $5_$10", ev_name="$van$")
    result = solve(result.data.replace(name="$1 _ $2", ev_ids=("$ev_a$",)), "greedy")
    fig = plot_summary(result)
    fig.canvas.draw()  # (where the parser failed)
    plt.close(fig)


def test_regression_a_long_name_is_cut_on_the_map():
    # a site named by its full address ran over its neighbours' labels
    long = "Transmitter site at the north end of the harbour road"
    labels, legend, caught = draw(network(long, ev_name="V" * 30))
    assert labels[0] == "Transmitter site at the\u2026" and len(labels[0]) == 24
    assert legend[-1] == "V" * 23 + "\u2026" and caught == []
