"""Ocean current models: the paper's formula, constants, vectorization, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.current import (
    CURRENT_KINDS,
    KNOT,
    ConstantCurrent,
    NoCurrent,
    PaperCurrent,
    make_current,
)
from cosim.errors import ScenarioError


def test_knot():
    assert KNOT == 1852.0 / 3600.0


@pytest.mark.parametrize(
    ("t", "speed_kn", "direction_deg"),
    [
        (0.0, 0.5, 50.0),
        (50 * math.pi, 0.6, 60.0),  # sin(0.01 t) = 1
        (150 * math.pi, 0.4, 40.0),  # sin(0.01 t) = -1
        (100.0, 0.5 + 0.1 * math.sin(1.0), 50.0 + 10.0 * math.sin(1.0)),
        (1000.0, 0.5 + 0.1 * math.sin(10.0), 50.0 + 10.0 * math.sin(10.0)),
    ],
)
def test_paper_current_formula(t, speed_kn, direction_deg):
    speed, direction = PaperCurrent().evaluate(t)
    assert speed == pytest.approx(speed_kn * 1852.0 / 3600.0, rel=1e-14)
    assert direction == pytest.approx(direction_deg * math.pi / 180.0, rel=1e-14)


def test_paper_current_coefficients_are_parameters():
    c = PaperCurrent(
        speed_kn=1.0,
        speed_amplitude_kn=0.5,
        speed_frequency=0.1,
        direction_deg=-90.0,
        direction_amplitude_deg=30.0,
        direction_frequency=0.2,
    )
    t = 7.0
    speed, direction = c.evaluate(t)
    assert speed == pytest.approx((1.0 + 0.5 * math.sin(0.7)) * KNOT)
    assert direction == pytest.approx(math.radians(-90.0 + 30.0 * math.sin(1.4)))


@pytest.mark.parametrize("model", [PaperCurrent(), ConstantCurrent(0.3, 120.0), NoCurrent()])
def test_evaluate_many_equals_evaluate(model):
    t = np.linspace(-10.0, 3000.0, 257)
    speed, direction = model.evaluate_many(t)
    assert speed.shape == direction.shape == t.shape
    for j, tj in enumerate(t):
        s, d = model.evaluate(float(tj))
        assert s == pytest.approx(speed[j], rel=1e-14, abs=1e-300)
        assert d == pytest.approx(direction[j], rel=1e-14, abs=1e-300)


def test_constant_and_none():
    s, d = ConstantCurrent(speed_kn=1.0, direction_deg=90.0).evaluate(123.0)
    assert (s, d) == (pytest.approx(KNOT), pytest.approx(math.pi / 2))
    assert NoCurrent().evaluate(5.0) == (0.0, 0.0)


def test_paper_current_stays_in_range_over_a_mission():
    speed, direction = PaperCurrent().evaluate_many(np.arange(0.0, 3000.0, 0.5))
    assert speed.min() >= 0.4 * KNOT - 1e-12 and speed.max() <= 0.6 * KNOT + 1e-12
    assert np.degrees(direction).min() >= 40.0 - 1e-9
    assert np.degrees(direction).max() <= 60.0 + 1e-9


def test_make_current():
    assert set(CURRENT_KINDS) == {"paper", "constant", "none"}
    assert make_current() == PaperCurrent()
    assert make_current("constant", speed_kn=0.2) == ConstantCurrent(0.2, 50.0)
    assert isinstance(make_current("none"), NoCurrent)


@pytest.mark.parametrize(
    ("kind", "params", "key"),
    [
        ("tide", {}, "kind"),
        (["paper"], {}, "kind"),
        ("paper", {"speed": 1.0}, "speed"),
        ("none", {"speed_kn": 1.0}, "speed_kn"),
        ("paper", {"speed_kn": -0.1, "speed_amplitude_kn": 0.0}, "speed_kn"),
        ("paper", {"speed_amplitude_kn": 0.6}, "speed_amplitude_kn"),
        ("paper", {"direction_deg": float("nan")}, "direction_deg"),
        ("paper", {"speed_frequency": float("inf")}, "speed_frequency"),
        ("paper", {"direction_amplitude_deg": "10"}, "direction_amplitude_deg"),
        ("constant", {"speed_kn": -1.0}, "speed_kn"),
        ("constant", {"direction_deg": True}, "direction_deg"),
    ],
)
def test_validation_names_the_key(kind, params, key):
    with pytest.raises(ScenarioError, match=rf"^{key}:"):
        make_current(kind, **params)


@pytest.mark.parametrize("model", [PaperCurrent(), ConstantCurrent(), NoCurrent()])
def test_non_finite_time_rejected(model):
    with pytest.raises(ValueError, match="^t:"):
        model.evaluate(float("nan"))
    with pytest.raises(ValueError, match="^t:"):
        model.evaluate_many(np.array([0.0, float("inf")]))
