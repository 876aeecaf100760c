"""Fixtures shared by several test modules."""

import control
import pytest

from pneusid.observer import PAPER_OBSERVER_POLES, design_observer
from pneusid.pfc import design_pfc

# The paper's identified model, eq. (1).
_EQ1 = control.tf([0, 0.001269, 0.0004517, -0.0003498], [1, -1.932, 1.09, -0.1577], 0.01)


@pytest.fixture(scope="module")
def design():
    """The paper's PFC design on eq. (1): λ = 0.95, n1 = 2."""
    return design_pfc(_EQ1, lam=0.95, n1=2)


@pytest.fixture(scope="module")
def observer(design):
    """The paper's observer (poles 0.05, 0.04, 0.001) for `design`."""
    return design_observer(design.A, design.C, PAPER_OBSERVER_POLES)
