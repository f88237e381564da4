"""TaskAttention: the task-specific attention W over the object hypotheses."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_objattn.perception.hypotheses import ObjectHypotheses

#: The sweep's hold threshold (the closed loop's TaskAttention(hold_below=)).
#: benchmarks/sweep_occlusion.py (8 held-out expert rollouts, 800 frames) chose it: with the orange hidden
#: (< 20 pixels visible, 36 frames) the box centre is a median 28 px from the
#: orange's true centre at 0.9, 93 px at 0.5 and 89 px with no hold (the
#: raw argmax); while seen, 2.1 % of frames are > 30 px off at 0.9, 5.1 %
#: raw. The attention's argmax on the visible orange is at p ~ 1.0, its
#: wrong argmaxes on the arm or brush at 0.25-0.9.
SWEEP_HOLD_BELOW = 0.9


class TaskAttention(LeafSystem):
    """object_hypotheses -> nu (per attention vector: box + probability).

    .. pydrake_system::

        name: TaskAttention
        input_ports:
        - object_hypotheses
        output_ports:
        - nu
        - probabilities

    p(o_i | w_j) = softmax_i(w_j . f(o_i)) with W frozen (loaded outside, from
    `objattn train-attention`). ``nu`` is (M * 5,): for each vector j the
    attended box (x0, y0, x1, y1) normalised to [0, 1] (x by the image width,
    y by its height) followed by its probability; the hard argmax box by
    default (the policy's input), the soft box sum_i g(o_i) p(o_i|w_j) with
    ``soft=True`` (its "probability" is then that of the argmax). With no
    hypotheses nu is all zeros. ``probabilities`` is the full (M, N) array.
    With the model's objectness prior beta > 0 (AttentionConfig) the argmax,
    its probability and ``probabilities`` are those of p(o_i | w_j) s_i^beta
    renormalised, s_i the proposals' objectness.
    Sample-and-hold at ``period``, offset to run after the ObjectFeaturizer.

    ``latch=True`` (the closed loop's setting) holds the first nu computed
    from a frame with hypotheses for the rest of the episode, while
    ``probabilities`` keep following the frames. The scene is static but the
    arm is not: on its way to the mug the forearm and the bottle hide the
    mug from the head camera for much of the pour, and the argmax then lands
    on the bottle or on a sliver of the handle. The policy is trained on the
    first frame's nu of each condition, so this is what it sees here too.
    ``hypotheses_held=True`` says that its input is latched too (the
    closed loop's ObjectFeaturizer(latch=True)): after nu is latched the
    update is skipped, since the probabilities could not change either.

    ``hold_below`` (the sweep's setting, with ``latch=False``): nu follows
    the frames (the orange rolls), but a vector whose argmax probability
    falls below ``hold_below`` keeps its last box from a frame where it was
    at least that (the object is hidden, by the arm or the brush, and the
    argmax has moved to whatever is left): `hold_confident`. Its probability
    entry is the current frame's.
    """

    def __init__(self, *, model, width: int, height: int, period: float,
                 offset: float = 3e-3, soft: bool = False, latch: bool = False,
                 hypotheses_held: bool = False, hold_below: float | None = None):
        super().__init__()
        if hold_below is not None and (latch or not 0.0 < hold_below < 1.0):
            raise ValueError(f"hold_below={hold_below!r} needs latch=False and a probability "
                             "in (0, 1)")
        self._hold_below = None if hold_below is None else float(hold_below)
        self._hypotheses_held = bool(hypotheses_held)
        if period <= 0:
            raise ValueError(f"period={period!r} must be > 0")
        self._model = model
        self._soft = bool(soft)
        self._latch = bool(latch)
        self._m = int(model.config.num_vectors)
        self._size = (int(width), int(height))
        self._hypotheses_port = self.DeclareAbstractInputPort(
            "object_hypotheses", AbstractValue.Make(ObjectHypotheses.empty(self._size)))
        self._nu_state = self.DeclareDiscreteState(5 * self._m)
        self._latched_state = self.DeclareDiscreteState(1)  # 1 once nu is latched
        # hold_below: per vector, 1 once it had a confident box.
        self._confident_state = self.DeclareDiscreteState(max(self._m, 1))
        self._probs_state = self.DeclareAbstractState(
            AbstractValue.Make(np.zeros((self._m, 0), np.float32)))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, offset, self._update)
        self._nu_port = self.DeclareStateOutputPort("nu", self._nu_state)
        self._probs_port = self.DeclareStateOutputPort("probabilities", self._probs_state)

    @property
    def num_vectors(self) -> int:
        return self._m

    def get_object_hypotheses_input_port(self):
        return self._hypotheses_port

    def get_nu_output_port(self):
        return self._nu_port

    def get_probabilities_output_port(self):
        return self._probs_port

    def attend(self, hypotheses: ObjectHypotheses) -> tuple[np.ndarray, np.ndarray]:
        """(nu (M, 5), probs (M, N)) of one frame: the calculation of _update."""
        import torch

        if hypotheses.image_size != self._size:
            raise ValueError(f"hypotheses are for a {hypotheses.image_size} image, "
                             f"expected {self._size}")
        boxes = hypotheses.normalized_boxes()
        nu_hard, prob, _, probs = self._model.hard_attention(hypotheses.features, boxes,
                                                                hypotheses.scores)
        nu = nu_hard[:, :4]
        if self._soft and len(hypotheses):
            with torch.no_grad():
                soft = self._model.soft_boxes(
                    torch.as_tensor(hypotheses.features)[None].to(self._model.W.dtype),
                    torch.as_tensor(boxes)[None].to(self._model.W.dtype),
                    torch.ones(1, len(hypotheses), dtype=torch.bool))[0]
            nu = soft.numpy()[:, :4]
        return np.hstack([nu, prob[:, None]]).astype(np.float32), probs

    def _update(self, context, state):
        latched = context.get_discrete_state(self._latched_state).GetAtIndex(0) > 0.5
        if self._latch and latched and self._hypotheses_held:
            return  # nu is held, and so are the hypotheses (and thus probabilities)
        hypotheses = self._hypotheses_port.Eval(context)
        nu, probs = self.attend(hypotheses)
        if self._hold_below is not None:
            confident = context.get_discrete_state(self._confident_state).get_value()[:self._m]
            previous = context.get_discrete_state(self._nu_state).get_value().reshape(self._m, 5)
            nu, confident = hold_confident(previous, confident > 0.5, nu, self._hold_below,
                                           has_hypotheses=len(hypotheses) > 0)
            state.get_mutable_discrete_state(self._confident_state).SetFromVector(
                np.concatenate([confident.astype(float), np.zeros(max(self._m, 1) - self._m)]))
        if not (self._latch and latched):
            state.get_mutable_discrete_state(self._nu_state).SetFromVector(nu.reshape(-1))
            if self._latch and len(hypotheses):
                state.get_mutable_discrete_state(self._latched_state).SetAtIndex(0, 1.0)
        state.get_mutable_abstract_state(self._probs_state).set_value(probs)


def hold_confident(previous, had_confident, nu, hold_below: float, *,
                   has_hypotheses: bool = True):
    """(nu (M, 5), confident (M,) bools) after one frame of the hold rule:
    vector j takes this frame's box when its probability is >= `hold_below`
    (or it never had a confident one), else keeps `previous[j]`'s box with
    this frame's probability. A frame without hypotheses holds every vector
    that had a box."""
    previous = np.asarray(previous, np.float32).reshape(-1, 5)
    nu = np.array(nu, np.float32, copy=True).reshape(-1, 5)
    had = np.asarray(had_confident, bool).reshape(-1)
    good = (nu[:, 4] >= hold_below) & bool(has_hypotheses)
    hold = ~good & had
    nu[hold, :4] = previous[hold, :4]
    return nu, had | good


def nu_from_vector(vector, num_vectors: int) -> np.ndarray:
    """(M, 5) view of the ``nu`` port's value."""
    values = vector.value() if isinstance(vector, BasicVector) else np.asarray(vector)
    return np.asarray(values, dtype=np.float32).reshape(num_vectors, 5)
