"""TaskAttention system: contract, hard/soft nu, N = 0."""

import numpy as np
import pytest
import torch
from pydrake.systems.analysis import Simulator

from drake_objattn.attention.config import AttentionConfig
from drake_objattn.attention.model import TaskAttentionModel
from drake_objattn.systems.task_attention import TaskAttention, nu_from_vector
from drake_objattn.perception.hypotheses import ObjectHypotheses

W, H = 320, 240


def _unit(rng, n, d=112):
    f = rng.normal(size=(n, d)).astype(np.float32)
    return f / np.linalg.norm(f, axis=1, keepdims=True)


@pytest.fixture
def frame():
    rng = np.random.default_rng(0)
    boxes = np.array([[10, 20, 50, 60], [100, 40, 160, 120], [200, 10, 260, 90]], np.float32)
    return ObjectHypotheses(boxes, np.array([0.9, 0.8, 0.7]), _unit(rng, 3), (W, H))


def _model(target_feature, m=1):
    torch.manual_seed(0)
    model = TaskAttentionModel(AttentionConfig(num_vectors=m, state_dim=20))
    model.init_vector_from_feature(0, target_feature)
    return model


def _run(system, hypotheses):
    simulator = Simulator(system)
    system.get_object_hypotheses_input_port().FixValue(simulator.get_mutable_context(), hypotheses)
    simulator.AdvanceTo(0.01)
    context = simulator.get_context()
    return (nu_from_vector(system.get_nu_output_port().Eval(context), system.num_vectors),
            system.get_probabilities_output_port().Eval(context))


def test_contract(frame):
    system = TaskAttention(model=_model(frame.features[1]), width=W, height=H, period=0.05)
    assert system.get_object_hypotheses_input_port().get_name() == "object_hypotheses"
    assert system.get_nu_output_port().get_name() == "nu"
    assert system.get_nu_output_port().size() == 5
    assert system.get_probabilities_output_port().get_name() == "probabilities"
    assert not system.HasAnyDirectFeedthrough()


def test_hard_nu_is_the_attended_box_normalised(frame):
    system = TaskAttention(model=_model(frame.features[1]), width=W, height=H, period=0.05)
    nu, probs = _run(system, frame)
    np.testing.assert_allclose(nu[0, :4], frame.boxes[1] / [W, H, W, H], rtol=1e-6)
    assert probs.shape == (1, 3) and int(np.argmax(probs[0])) == 1
    np.testing.assert_allclose(nu[0, 4], probs[0, 1], rtol=1e-6)
    np.testing.assert_allclose(probs.sum(), 1.0, rtol=1e-5)


def test_soft_nu_is_the_probability_weighted_box(frame):
    system = TaskAttention(model=_model(frame.features[1]), width=W, height=H, period=0.05,
                           soft=True)
    nu, probs = _run(system, frame)
    expected = probs[0] @ (frame.boxes / [W, H, W, H])
    np.testing.assert_allclose(nu[0, :4], expected, rtol=1e-5)


def test_no_hypotheses_gives_zeros(frame):
    system = TaskAttention(model=_model(frame.features[1]), width=W, height=H, period=0.05)
    nu, probs = _run(system, ObjectHypotheses.empty((W, H), 112))
    np.testing.assert_array_equal(nu, np.zeros((1, 5)))
    assert probs.shape == (1, 0)


def test_wrong_image_size_is_named(frame):
    system = TaskAttention(model=_model(frame.features[1]), width=W, height=H, period=0.05)
    other = ObjectHypotheses(frame.boxes, frame.scores, frame.features, (640, 480))
    with pytest.raises(Exception, match="640, 480"):
        _run(system, other)


def _latched(frame):
    """(system, simulator, context, hypotheses port) of a latching TaskAttention."""
    system = TaskAttention(model=_model(frame.features[1]), width=W, height=H, period=0.05,
                           latch=True)
    simulator = Simulator(system)
    context = simulator.get_mutable_context()
    return system, simulator, context, system.get_object_hypotheses_input_port()


def test_latch_holds_the_first_nu_while_probabilities_follow(frame):
    system, simulator, context, port = _latched(frame)
    port.FixValue(context, frame)
    simulator.AdvanceTo(0.01)
    first = nu_from_vector(system.get_nu_output_port().Eval(context), 1).copy()
    # The next frame makes box 2 the argmax: nu stays, the probabilities move.
    moved = ObjectHypotheses(frame.boxes, frame.scores, frame.features[[0, 2, 1]], (W, H))
    port.FixValue(context, moved)
    simulator.AdvanceTo(0.06)
    np.testing.assert_array_equal(nu_from_vector(system.get_nu_output_port().Eval(context), 1),
                                  first)
    probs = system.get_probabilities_output_port().Eval(context)
    assert int(np.argmax(probs[0])) == 2
    np.testing.assert_allclose(first[0, :4], frame.normalized_boxes()[1], atol=1e-6)


def test_latch_waits_for_a_frame_with_hypotheses(frame):
    system, simulator, context, port = _latched(frame)
    port.FixValue(context, ObjectHypotheses.empty((W, H), frame.feature_dim))
    simulator.AdvanceTo(0.01)
    assert np.all(nu_from_vector(system.get_nu_output_port().Eval(context), 1) == 0)
    port.FixValue(context, frame)
    simulator.AdvanceTo(0.06)
    np.testing.assert_allclose(nu_from_vector(system.get_nu_output_port().Eval(context), 1)[0, :4],
                               frame.normalized_boxes()[1], atol=1e-6)
