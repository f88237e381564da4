"""ArmStepModel: continuous Jacobians are exact; the discrete step is the
simulation's arm."""

import numpy as np
import pytest

from drake_objattn.scenario import load_scenario
from drake_objattn.world.arm_dynamics import ArmStepModel

from conftest import DIAGRAMS


@pytest.fixture(scope="module")
def model():
    return ArmStepModel(load_scenario(filename=DIAGRAMS / "pour.yaml"))


def _xdot(model, x, u):
    return model.continuous_jacobians(x, u)[2]


def test_continuous_jacobians_match_finite_differences(model):
    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    x = np.concatenate([scenario.pr2.right_arm_q0, np.linspace(-0.2, 0.2, 7)])
    u = np.array([2.0, -1.0, 0.5, 1.0, 0.1, 0.2, -0.1])
    A, B, _ = model.continuous_jacobians(x, u)
    eps = 1e-6
    for i in range(14):
        dx = np.zeros(14)
        dx[i] = eps
        np.testing.assert_allclose(A[:, i], (_xdot(model, x + dx, u) - _xdot(model, x - dx, u)) / (2 * eps),
                                   rtol=1e-5, atol=1e-6)
    for i in range(7):
        du = np.zeros(7)
        du[i] = eps
        np.testing.assert_allclose(B[:, i], (_xdot(model, x, u + du) - _xdot(model, x, u - du)) / (2 * eps),
                                   rtol=1e-5, atol=1e-6)


def test_gravity_free_arm_at_rest_stays_and_the_linearisation_agrees(model):
    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    x = np.concatenate([scenario.pr2.right_arm_q0, np.zeros(7)])
    np.testing.assert_allclose(model.step(x, np.zeros(7)), x, atol=1e-12)
    F, f = model.linearize(x, np.zeros(7))
    np.testing.assert_allclose(F @ np.concatenate([x, np.zeros(7)]) + f, x, atol=1e-12)
    # A small shoulder torque: both move the shoulder the same way, similarly far.
    u = np.array([0.5, 0, 0, 0, 0, 0, 0])
    real, lin = model.step(x, u) - x, F @ np.concatenate([x, u]) + f - x
    assert real[7] > 0 and lin[7] > 0
    np.testing.assert_allclose(lin[7], real[7], rtol=0.1)


def test_bad_state_is_named(model):
    with pytest.raises(ValueError, match="x must have 14"):
        model.step(np.zeros(3), np.zeros(7))
    with pytest.raises(ValueError, match="u has non-finite"):
        model.linearize(np.zeros(14), np.full(7, np.nan))
