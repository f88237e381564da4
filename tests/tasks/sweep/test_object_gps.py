"""GPS local controllers that see the orange (tasks/sweep/object_gps.py): the
controller, a Drake system on the task state, moves the brush with the
orange; the policy's inputs carry no ground truth."""

import numpy as np
import pytest

from drake_objattn.resources import diagrams_dir
from drake_objattn.scenario import load_scenario


@pytest.fixture(scope="module")
def problem():
    from drake_objattn.tasks.sweep.object_gps import SweepObjectGpsProblem

    scenario = load_scenario(filename=diagrams_dir() / "sweep.yaml")
    return SweepObjectGpsProblem(scenario, num_conditions=1, progress=False)


def _front_edge_after_one_period(problem, t, x, u):
    """The brush's front edge one control period after holding u from x
    (the arm-only model)."""
    x_next = problem.dynamics.step(x[:14], u)
    return problem.kinematics.mouth_and_axis(x_next[:7])[0]


def test_the_local_controller_moves_the_brush_with_the_orange(problem):
    """Mid-push, the orange moved 2 cm across the push to either side in the
    task state the LinearGaussianController reads (through SweepTaskState
    in the world's diagram): the commanded torque moves the brush's front
    edge the same way, by millimetres within one control period."""
    from drake_objattn.tasks.sweep.expert import PUSH_START_S
    from drake_objattn.tasks.sweep.object_sampler import object_models
    from drake_objattn.tasks.sweep.task_state import ORANGE_P

    controller = problem.initial_controller(0, init_var=0.1)
    assert controller.K.shape == (problem.T, 7, 23)
    sampler, _, _ = object_models(problem.sample_spec(0))
    cost = problem.conditions[0].cost
    n = np.linalg.eigh(cost.across)[1][:, 1]  # the horizontal normal to the push
    t = int(round((PUSH_START_S + 0.3) / problem.dt))
    x_nom = problem.nominal_states[0][t]
    from drake_objattn.tasks.sweep.success import sweep_objects

    fruit, _ = sweep_objects(problem.conditions[0].scenario)
    body = sampler.world.objects[fruit].body
    edges, actions = [], []
    for side in (-1.0, 1.0):
        context = sampler.context_at(x_nom[:14])
        plant_context = sampler.plant.GetMyMutableContextFromRoot(context)
        X_WF = sampler.plant.EvalBodyPoseInWorld(plant_context, body)
        orange = x_nom[ORANGE_P] + side * 0.02 * np.array([*n, 0.0])
        X_WF.set_translation(X_WF.translation() + (orange - sampler.reader.read(plant_context)[ORANGE_P]))
        sampler.plant.SetFreeBodyPose(plant_context, body, X_WF)
        sampler.controller.set_controller(sampler.controller.GetMyMutableContextFromRoot(context),
                                          controller.K, controller.k)
        context.SetTime(t * problem.dt - 1e-6)
        sampler._simulator.Initialize()
        sampler._simulator.AdvanceTo(t * problem.dt + 1e-6)
        _, X, U = sampler.controller.get_record(sampler.controller.GetMyContextFromRoot(context))
        np.testing.assert_allclose(X[-1][ORANGE_P], orange, atol=1e-3)  # the system read it
        actions.append(U[-1])
        edges.append(_front_edge_after_one_period(problem, t, x_nom, U[-1]))
    assert not np.allclose(actions[0], actions[1], atol=0.05)
    moved = float((edges[1] - edges[0])[:2] @ n)
    assert moved > 1e-3, f"the brush moved {moved * 1000:.2f} mm toward the orange's side"


def test_the_policy_sees_the_arm_and_nu_only(problem):
    """The blind problem's observation of two task states that differ only in
    the objects is the same, its Jacobian has no object columns, and it is
    the network's input width; with vision only the orange's box moves with
    the orange (nu's model, tasks/sweep/nu_model.py), never with the
    orange's velocity or the dustpan."""
    from drake_objattn.gps.policy_net import PolicyConfig
    from drake_objattn.tasks.sweep.nu_model import NuModel
    from drake_objattn.tasks.sweep.object_sampler import policy_observation
    from drake_objattn.tasks.sweep.task_state import ARM, DUSTPAN, OBJECTS, ORANGE_P, ORANGE_V

    X = np.repeat(problem.nominal_states[0][None, 60], problem.T, 0)
    Y = X.copy()
    Y[:, OBJECTS] += 0.05
    O_x, D = problem.observations(0, X)
    O_y, _ = problem.observations(0, Y)
    assert np.array_equal(O_x, O_y)
    assert not np.any(D[:, :, OBJECTS])
    assert O_x.shape[1] == PolicyConfig(num_vectors=0).obs_dim
    # With two vectors (orange first), a camera 1 m behind the orange looking along +x.
    T = 3
    X_CW = np.eye(4)
    X_CW[:3, :3] = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
    X_CW[:3, 3] = -X_CW[:3, :3] @ (X[0, ORANGE_P] - np.array([1.0, 0.0, 0.0]))
    model = NuModel(nu=np.full((T, 2, 4), 0.5), centre=np.full((T, 2, 2), 0.5), orange_vector=0,
                    X_CW=X_CW, intrinsics=(300.0, 300.0, 160.0, 120.0, 320, 240))
    x = X[0].copy()
    base = policy_observation(problem.kinematics, x, model, 1)
    assert len(base) == PolicyConfig(num_vectors=2).obs_dim
    for part, moves in ((ORANGE_P, True), (ORANGE_V, False), (DUSTPAN, False)):
        y = x.copy()
        y[part] += 0.03
        seen = policy_observation(problem.kinematics, y, model, 1)
        assert np.array_equal(seen[:20], base[:20])  # the arm's features
        assert np.array_equal(seen[28:], base[28:])  # the dustpan's box
        assert (not np.allclose(seen[20:24], base[20:24])) == moves
    assert np.array_equal(policy_observation(problem.kinematics, x, model, 1)[:14], x[ARM])


def test_pooled_fit_recovers_a_coupling_and_keeps_the_prior_without_data():
    """fit_rows: samples of x' = A (x, u) + f_i (one shared slope, a
    condition's own intercept) give A back; rows with no spread in the
    data keep the prior's slope."""
    from drake_objattn.gps.object_dynamics import fit_rows

    rng = np.random.default_rng(0)
    n, m, T, N = 3, 1, 6, 4
    A = np.array([[1.0, 0.1, 0.0, 0.5], [0.0, 0.9, 0.2, -0.3], [0.0, 0.0, 1.0, 0.0]])
    samples, prior = [], []
    for i in range(20):
        X = np.zeros((N, T, n))
        U = rng.standard_normal((N, T, m))
        X[:, 0] = rng.standard_normal((N, n)) + i
        X[:, 0, 2] = i  # the last entry never varies within a condition
        for t in range(T - 1):
            X[:, t + 1] = np.concatenate([X[:, t], U[:, t]], axis=1) @ A.T + 0.3 * i
        samples.append((X, U))
        F0 = np.zeros((T - 1, n, n + m))
        F0[:, 2, 2] = 1.0
        prior.append((F0, np.zeros((T - 1, n))))
    fitted = fit_rows(samples, prior, [0, 1, 2], window=1, strength=1e-3)
    for F, _ in fitted:
        steps = F.shape[0]
        np.testing.assert_allclose(F[:, :2, :2], np.broadcast_to(A[:2, :2], (steps, 2, 2)),
                                   atol=1e-2)
        np.testing.assert_allclose(F[:, :2, 3], np.broadcast_to(A[:2, 3], (steps, 2)),
                                   atol=1e-2)
        np.testing.assert_allclose(F[:, 2, :], np.broadcast_to([0.0, 0.0, 1.0, 0.0],
                                                               (steps, 4)))  # the prior's
    X, U = samples[5]
    F, f = fitted[5]
    pred = np.einsum("tij,ntj->nti", F, np.concatenate([X, U], axis=2)[:, :-1]) + f
    np.testing.assert_allclose(pred[:, :, :2], X[:, 1:, :2], atol=1e-2)
    with pytest.raises(ValueError, match="strength"):
        fit_rows(samples, prior, [0], strength=0.0)


def test_object_state_is_the_sweeps_only():
    from drake_objattn.tasks.sweep.object_gps import SweepObjectGpsProblem
    from drake_objattn.tasks.train_policy import gps_problem_class

    assert gps_problem_class("sweep", object_state=True) is SweepObjectGpsProblem
    with pytest.raises(ValueError, match="object_state"):
        gps_problem_class("pour", object_state=True)
