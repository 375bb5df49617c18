"""The closed-chain dynamics' hard stops (the .osim's law) and the travel it refuses to leave
unless asked (both arms)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from meii_model.dynamics import ACTUATED_COORDINATES, Dynamics
from meii_model.errors import InputError
from meii_model.robot import physics

NEUTRAL = np.array([0.0, 0.0, 0.12, 0.12, 0.12])


@pytest.mark.parametrize("arm", ["right", "left"])
@pytest.mark.parametrize(("index", "value"), [(0, 0.06), (1, -1.8), (2, 0.134), (4, 0.049)])
def test_a_state_outside_the_travel_is_refused_naming_the_coordinate_and_range(
        models, arm, index, value):  # fmt: skip
    dyn = Dynamics(models[arm])
    u = NEUTRAL.copy()
    u[index] = value
    name = ACTUATED_COORDINATES[index]
    c = models[arm].coordinate(name)
    unit = "rad" if index < 2 else "m"
    text = (re.escape(f"{name} = {value:.6g} {unit}") + ".*"
            + re.escape(f"travel {c.lower:.6g} {unit}") + ".*"
            + re.escape(f".. {c.upper:.6g} {unit}"))
    if unit == "rad":  # degrees beside radians, for the reader
        text += ".*" + re.escape(f"({math.degrees(c.upper):.2f} deg)")
    for call in (lambda: dyn.forward(u, np.zeros(5), np.zeros(5)),
                 lambda: dyn.inverse(u, np.zeros(5), np.zeros(5)),
                 lambda: dyn.gravity(u), lambda: dyn.potential_energy(u)):  # fmt: skip
        with pytest.raises(InputError, match=text):
            call()
    accepted = Dynamics(models[arm], beyond_travel=True).forward(u, np.zeros(5), np.zeros(5))
    assert np.all(np.isfinite(accepted))


def test_an_anatomical_pose_whose_rails_leave_the_travel_is_refused(models):
    dyn = Dynamics(models["right"])
    with pytest.raises(InputError, match="rail1_translation = .* outside its travel"):
        dyn.gravity(np.array([0.0, 0.0, 0.0, 0.0, 0.128]), "anatomical")  # rails at 0.138 m


@pytest.mark.parametrize("arm", ["right", "left"])
def test_beyond_a_limit_the_stops_push_back_through_the_closed_chain(models, arm):
    """2 mm past rail 1's upper stop, moving out: the stop's force (the .osim's law) enters
    the equations of motion as a force on rail 1 alone, u_ddot changes by M^-1 Q_stops, and
    within the travel the stops are zero."""
    model = models[arm]
    with_stops = Dynamics(model, beyond_travel=True)
    without = Dynamics(model, stops=False, beyond_travel=True)
    u = np.array([0.0, 0.0, 0.135, 0.12, 0.12])
    du = np.array([0.0, 0.0, 0.01, 0.0, 0.0])
    terms = with_stops.terms(u, du)
    stop = physics.hard_stops(model)[2]
    expected = np.zeros(5)
    expected[2] = -(stop.stiffness * 0.002 + stop.damping * 0.01)
    np.testing.assert_allclose(terms.stops[0], expected, rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(with_stops.stop_forces(u, du), terms.stops)  # one state
    change = with_stops.forward(u, du, np.zeros(5)) - without.forward(u, du, np.zeros(5))
    np.testing.assert_allclose(change[0], np.linalg.solve(terms.mass[0], expected),
                               rtol=1e-9, atol=1e-12)  # fmt: skip
    assert change[0, 2] < 0  # pushed back into the travel
    inside = with_stops.terms(NEUTRAL, np.ones(5) * 0.01)
    assert not np.any(inside.stops)
    np.testing.assert_array_equal(with_stops.inverse(NEUTRAL, du, np.zeros(5)),
                                  without.inverse(NEUTRAL, du, np.zeros(5)))  # fmt: skip


def test_stops_name_actuated_coordinates_only(models):
    stop = physics.hard_stops(models["right"])[0]
    from dataclasses import replace

    with pytest.raises(InputError, match="stops: cart_x is not an actuated coordinate"):
        Dynamics(models["right"], stops=[replace(stop, coordinate="cart_x")])
