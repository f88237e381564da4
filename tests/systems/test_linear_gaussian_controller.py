"""LinearGaussianController contract, rollouts against numpy, and smoothed_noise."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LinearSystem

from drake_objattn.systems.linear_gaussian_controller import (
    LinearGaussianController,
    smoothed_noise,
)

DT = 0.05
T = 20
# Two discrete double integrators (the exact 0.05 s step): n = 4, m = 2.
_A1 = np.array([[1.0, DT], [0.0, 1.0]])
_B1 = np.array([[0.5 * DT * DT], [DT]])
A = np.kron(np.eye(2), _A1)
B = np.kron(np.eye(2), _B1)
N, M = 4, 2
X0 = np.array([0.3, -0.1, -0.2, 0.4])


class _Loop:
    """The controller closed around the linear plant; one diagram for every test."""

    def __init__(self, *, horizon=T, effort_limits=None):
        builder = DiagramBuilder()
        self.plant = builder.AddNamedSystem(
            "plant", LinearSystem(A, B, np.eye(N), np.zeros((N, M)), DT))
        self.controller = LinearGaussianController.AddToBuilder(
            builder=builder, num_states=N, num_inputs=M, horizon=horizon, dt=DT,
            effort_limits=effort_limits)
        builder.Connect(self.plant.get_output_port(), self.controller.get_state_input_port())
        builder.Connect(self.controller.get_action_output_port(), self.plant.get_input_port())
        self.diagram = builder.Build()
        self.default_context = self.diagram.CreateDefaultContext()
        self.simulator = Simulator(self.diagram)

    def run(self, K, k, noise, *, steps=T, x0=X0):
        """Resets the one context, swaps in the sample's controller, simulates."""
        root = self.simulator.get_mutable_context()
        root.SetTimeStateAndParametersFrom(self.default_context)
        self.plant.GetMyMutableContextFromRoot(root).SetDiscreteState(x0)
        context = self.controller.GetMyMutableContextFromRoot(root)
        self.controller.set_controller(context, K, k, noise)
        self.simulator.Initialize()
        # Updates at 0, dt, ..., (steps - 1) dt; the one at steps * dt is not handled.
        self.simulator.AdvanceTo(steps * DT)
        return self.controller.get_record(context)


def _numpy_rollout(K, k, noise, *, steps=T, x0=X0, limits=None):
    x, xs, us = np.array(x0), [], []
    for step in range(steps):
        i = min(step, len(K) - 1)
        u = K[i] @ x + k[i] + noise[i]
        if limits is not None:
            u = np.clip(u, -limits, limits)
        xs.append(x)
        us.append(u)
        x = A @ x + B @ u
    return np.array(xs), np.array(us)


def _gains(seed, horizon=T):
    rng = np.random.default_rng(seed)
    # A stabilising PD gain per integrator, perturbed per step: time-varying K.
    K = np.kron(np.eye(2), [[-4.0, -3.0]])[None] + 0.3 * rng.standard_normal((horizon, M, N))
    k = 0.5 * rng.standard_normal((horizon, M))
    return K, k


@pytest.fixture(scope="module")
def loop():
    return _Loop()


def test_ports_feedthrough_and_state():
    controller = LinearGaussianController(num_states=14, num_inputs=7, horizon=100)
    state = controller.get_state_input_port()
    action = controller.get_action_output_port()
    assert (state.get_name(), state.size()) == ("state", 14)
    assert (action.get_name(), action.size()) == ("action", 7)
    assert not controller.HasDirectFeedthrough(state.get_index(), action.get_index())
    assert not controller.HasAnyDirectFeedthrough()
    assert controller.num_continuous_states() == 0
    assert controller.num_discrete_state_groups() == 1
    assert controller.num_abstract_states() == 1
    assert controller.num_abstract_parameters() == 1
    assert (controller.num_states, controller.num_inputs, controller.horizon,
            controller.dt) == (14, 7, 100, 0.05)
    context = controller.CreateDefaultContext()
    np.testing.assert_allclose(action.Eval(context), np.zeros(7), atol=0)
    times, X, U = controller.get_record(context)
    assert times.shape == (0,) and X.shape == (0, 14) and U.shape == (0, 7)


def test_add_to_builder_names_the_system():
    builder = DiagramBuilder()
    controller = LinearGaussianController.AddToBuilder(
        builder=builder, num_states=3, num_inputs=1, horizon=5)
    assert controller.get_name() == "controller"


def test_step_index_rounds_and_clamps():
    controller = LinearGaussianController(num_states=1, num_inputs=1, horizon=4, dt=0.05)
    assert [controller.step_index(t) for t in (0.0, 0.05 - 1e-12, 0.1, 0.15000000000000002,
                                               0.2, 10.0)] == [0, 1, 2, 3, 3, 3]


def test_zero_noise_reproduces_the_nominal_rollout(loop):
    K, k = _gains(0)
    times, X, U = loop.run(K, k, np.zeros((T, M)))
    X_ref, U_ref = _numpy_rollout(K, k, np.zeros((T, M)))
    np.testing.assert_allclose(times, DT * np.arange(T), rtol=0, atol=1e-12)
    assert X.shape == (T, N) and U.shape == (T, M)
    np.testing.assert_allclose(X, X_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(U, U_ref, rtol=0, atol=1e-9)
    # noise=None is the same zero-noise controller.
    _, X_none, U_none = loop.run(K, k, None)
    np.testing.assert_allclose(X_none, X_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(U_none, U_ref, rtol=0, atol=1e-9)


def test_swapping_gains_and_noise_on_one_diagram(loop):
    rng = np.random.default_rng(7)
    samples = []
    for seed in (1, 2):
        K, k = _gains(seed)
        noise = smoothed_noise(rng, T, M, std=0.2, smoothing_sigma=1.5)
        samples.append((K, k, noise))
    results = [loop.run(*sample) for sample in samples]
    expected = [_numpy_rollout(*sample) for sample in samples]
    for (_, X, U), (X_ref, U_ref) in zip(results, expected):
        np.testing.assert_allclose(X, X_ref, rtol=0, atol=1e-9)
        np.testing.assert_allclose(U, U_ref, rtol=0, atol=1e-9)
    assert np.abs(expected[0][1] - expected[1][1]).max() > 0.1  # really two rollouts
    # Same gains, different noise: the noise is what differs.
    K, k, noise = samples[0]
    _, _, U_other = loop.run(K, k, samples[1][2])
    np.testing.assert_allclose(U_other, _numpy_rollout(K, k, samples[1][2])[1], atol=1e-9)
    # And back again: nothing from the earlier samples lingers.
    _, X_again, U_again = loop.run(*samples[0])
    np.testing.assert_allclose(X_again, expected[0][0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(U_again, expected[0][1], rtol=0, atol=1e-9)


def test_last_gains_are_held_past_the_horizon():
    short = _Loop(horizon=5)
    K, k = _gains(3, horizon=5)
    noise = 0.1 * np.random.default_rng(3).standard_normal((5, M))
    times, X, U = short.run(K, k, noise, steps=12)
    assert times.shape == (12,)
    X_ref, U_ref = _numpy_rollout(K, k, noise, steps=12)
    np.testing.assert_allclose(X, X_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(U, U_ref, rtol=0, atol=1e-9)


def test_effort_limits_clip_the_recorded_action():
    limits = np.array([0.5, 0.2])
    clipped = _Loop(effort_limits=limits)
    K, k = _gains(4)
    k = k + 3.0  # saturates
    times, X, U = clipped.run(K, k, np.zeros((T, M)))
    X_ref, U_ref = _numpy_rollout(K, k, np.zeros((T, M)), limits=limits)
    assert np.any(np.abs(U_ref) == limits)
    np.testing.assert_allclose(U, U_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(X, X_ref, rtol=0, atol=1e-9)


def test_record_reset_and_context_clones():
    K, k = _gains(5)
    loop = _Loop()
    loop.run(K, k, None, steps=4)
    root = loop.simulator.get_mutable_context()
    context = loop.controller.GetMyMutableContextFromRoot(root)
    clone = loop.controller.GetMyContextFromRoot(root.Clone())
    loop.simulator.AdvanceTo(6 * DT)  # two more updates, not seen by the clone
    assert loop.controller.get_record(context)[0].shape == (6,)
    times, X, U = loop.controller.get_record(clone)
    assert times.shape == (4,) and X.shape == (4, N) and U.shape == (4, M)
    loop.controller.reset_record(context)
    assert loop.controller.get_record(context)[0].shape == (0,)
    # set_controller clears the record and the held action.
    loop.run(K, k, None, steps=3)
    loop.controller.set_controller(context, K, k)
    assert loop.controller.get_record(context)[0].shape == (0,)
    np.testing.assert_allclose(loop.controller.get_action_output_port().Eval(context),
                               np.zeros(M), atol=0)
    gains = loop.controller.get_controller(context)
    np.testing.assert_allclose(gains.K, K, atol=0)
    assert not gains.K.flags.writeable


@pytest.mark.parametrize("which, shape, message", [
    ("K", (T, M, N + 1), r"K has shape \(20, 2, 5\), expected \(20, 2, 4\)"),
    ("K", (T - 1, M, N), r"K has shape \(19, 2, 4\), expected \(20, 2, 4\)"),
    ("k", (T, M, 1), r"k has shape \(20, 2, 1\), expected \(20, 2\)"),
    ("noise", (M, T), r"noise has shape \(2, 20\), expected \(20, 2\)"),
])
def test_bad_gain_shapes_raise_the_named_error(which, shape, message):
    controller = LinearGaussianController(num_states=N, num_inputs=M, horizon=T)
    context = controller.CreateDefaultContext()
    arrays = {"K": np.zeros((T, M, N)), "k": np.zeros((T, M)), "noise": np.zeros((T, M))}
    arrays[which] = np.zeros(shape)
    with pytest.raises(ValueError, match=message):
        controller.set_controller(context, arrays["K"], arrays["k"], arrays["noise"])


def test_non_finite_gains_raise():
    controller = LinearGaussianController(num_states=N, num_inputs=M, horizon=T)
    context = controller.CreateDefaultContext()
    k = np.zeros((T, M))
    k[3, 1] = np.nan
    with pytest.raises(ValueError, match="k has non-finite entries"):
        controller.set_controller(context, np.zeros((T, M, N)), k, None)


@pytest.mark.parametrize("kwargs, match", [
    (dict(num_states=0, num_inputs=1, horizon=5), "num_states=0 must be a positive integer"),
    (dict(num_states=2, num_inputs=1.5, horizon=5), "num_inputs=1.5 must be"),
    (dict(num_states=2, num_inputs=1, horizon=-1), "horizon=-1 must be"),
    (dict(num_states=2, num_inputs=1, horizon=5, dt=0.0), r"dt=0.0 must be finite and > 0"),
    (dict(num_states=2, num_inputs=2, horizon=5, effort_limits=[1.0]),
     r"effort_limits=\[1.0\] must have shape \(2,\), got \(1,\)"),
    (dict(num_states=2, num_inputs=2, horizon=5, effort_limits=[1.0, 0.0]),
     r"effort_limits=\[1.0, 0.0\] must be finite and > 0"),
])
def test_bad_constructor_arguments_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LinearGaussianController(**kwargs)


def test_smoothed_noise_is_seeded_and_unit_variance():
    a = smoothed_noise(np.random.default_rng(11), 100, 7, std=1.0, smoothing_sigma=2.0)
    b = smoothed_noise(np.random.default_rng(11), 100, 7, std=1.0, smoothing_sigma=2.0)
    c = smoothed_noise(np.random.default_rng(12), 100, 7, std=1.0, smoothing_sigma=2.0)
    assert a.shape == (100, 7)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0.5
    np.testing.assert_allclose(a.var(axis=0), np.ones(7), rtol=1e-12)
    std = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 1.0, 2.0])
    scaled = smoothed_noise(np.random.default_rng(11), 100, 7, std=std, smoothing_sigma=2.0)
    np.testing.assert_allclose(scaled, a * std, rtol=1e-12)
    np.testing.assert_allclose(scaled.var(axis=0), std**2, rtol=1e-12)


def test_smoothing_correlates_neighbouring_steps():
    def lag1(noise):
        return np.mean([np.corrcoef(noise[:-1, j], noise[1:, j])[0, 1]
                        for j in range(noise.shape[1])])

    raw = smoothed_noise(np.random.default_rng(0), 400, 4, smoothing_sigma=0.0)
    smooth = smoothed_noise(np.random.default_rng(0), 400, 4, smoothing_sigma=3.0)
    # Unsmoothed: the generator's standard normals, scaled only.
    np.testing.assert_array_equal(raw, np.random.default_rng(0).standard_normal((400, 4)))
    assert abs(lag1(raw)) < 0.15
    assert lag1(smooth) > 0.9


def test_smoothed_noise_matches_scipy_gaussian_filter():
    ndimage = pytest.importorskip("scipy.ndimage")
    for T_, sigma in ((100, 2.0), (6, 4.0), (1, 1.0)):
        draws = np.random.default_rng(5).standard_normal((T_, 3))
        filtered = ndimage.gaussian_filter1d(draws, sigma, axis=0, mode="reflect")
        if T_ > 1:
            filtered = filtered / np.sqrt(filtered.var(axis=0))
        noise = smoothed_noise(np.random.default_rng(5), T_, 3, std=0.5, smoothing_sigma=sigma)
        np.testing.assert_allclose(noise, 0.5 * filtered, rtol=1e-10, atol=1e-12)


def test_smoothed_noise_rejects_bad_arguments():
    with pytest.raises(TypeError, match="numpy.random.Generator"):
        smoothed_noise(np.random.RandomState(0), 10, 2, std=1.0, smoothing_sigma=1.0)
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=r"std=.*must be"):
        smoothed_noise(rng, 10, 2, std=[1.0, 2.0, 3.0], smoothing_sigma=1.0)
    with pytest.raises(ValueError, match=r"smoothing_sigma=-1.0"):
        smoothed_noise(rng, 10, 2, std=1.0, smoothing_sigma=-1.0)
    with pytest.raises(ValueError, match=r"T=0"):
        smoothed_noise(rng, 0, 2, std=1.0, smoothing_sigma=1.0)
