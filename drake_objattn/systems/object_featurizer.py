"""ObjectFeaturizer: the semantic vector f(o_i) of every hypothesis."""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from drake_objattn.perception.hypotheses import ObjectHypotheses
from drake_objattn.systems.region_proposer import BackboneMaps, rgb_from_image


class ObjectFeaturizer(LeafSystem):
    """(rgb_image, object_hypotheses, backbone_maps) -> object_hypotheses with f(o_i).

    .. pydrake_system::

        name: ObjectFeaturizer
        input_ports:
        - rgb_image
        - object_hypotheses
        - backbone_maps
        output_ports:
        - object_hypotheses

    f(o_i): ImageNet conv features mean-pooled over the box, L2-normalised
    (unit rows of dimension ``feature_dim``). In ``shared`` mode the maps of
    the RegionProposer's pass are pooled (``backbone_maps``, same frame); in
    ``crop`` mode every box is cropped from ``rgb_image`` and run through the
    backbone; with a perception that reads depth, occluders are greyed out
    of each crop using the depth image the RegionProposer passes along in
    ``backbone_maps``. Sample-and-hold at ``period``, offset to run after the proposer
    at the same tick; the output is a state port (no direct feedthrough).

    ``latch=True`` (the closed loop's setting, where TaskAttention latches nu
    on the first frame with hypotheses) computes f(o) until a frame has
    hypotheses and holds them from then on, so a costly f(o) (context crops
    through the whole network) is paid once per episode, not at every tick.
    """

    def __init__(self, *, perception, width: int, height: int, period: float,
                 offset: float = 2e-3, latch: bool = False):
        super().__init__()
        if period <= 0:
            raise ValueError(f"period={period!r} must be > 0")
        self._perception = perception
        self._size = (int(width), int(height))
        self._rgb_port = self.DeclareAbstractInputPort(
            "rgb_image", AbstractValue.Make(ImageRgba8U(width, height)))
        self._hypotheses_in = self.DeclareAbstractInputPort(
            "object_hypotheses", AbstractValue.Make(ObjectHypotheses.empty(self._size)))
        self._maps_port = self.DeclareAbstractInputPort(
            "backbone_maps", AbstractValue.Make(BackboneMaps()))
        self._latch = bool(latch)
        self._state = self.DeclareAbstractState(AbstractValue.Make(
            ObjectHypotheses.empty(self._size, perception.feature_dim)))
        self._latched_state = self.DeclareDiscreteState(1)  # 1 once f(o) is held
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, offset, self._update)
        self._hypotheses_out = self.DeclareStateOutputPort("object_hypotheses", self._state)

    @staticmethod
    def AddToBuilder(*, builder, perception, camera_port, proposer, width, height, period,
                     latch=False, name="object_featurizer"):
        system = builder.AddNamedSystem(
            name, ObjectFeaturizer(perception=perception, width=width, height=height,
                                   period=period, latch=latch))
        builder.Connect(camera_port, system.get_rgb_image_input_port())
        builder.Connect(proposer.get_object_hypotheses_output_port(),
                        system.get_object_hypotheses_input_port())
        builder.Connect(proposer.get_backbone_maps_output_port(),
                        system.get_backbone_maps_input_port())
        return system

    def get_rgb_image_input_port(self):
        return self._rgb_port

    def get_object_hypotheses_input_port(self):
        return self._hypotheses_in

    def get_backbone_maps_input_port(self):
        return self._maps_port

    def get_object_hypotheses_output_port(self):
        return self._hypotheses_out

    def _update(self, context, state):
        if self._latch and context.get_discrete_state(self._latched_state).GetAtIndex(0) > 0.5:
            return
        hypotheses = self._hypotheses_in.Eval(context)
        frame = self._maps_port.Eval(context)
        rgb = rgb_from_image(self._rgb_port.Eval(context), self._size)
        features = self._perception.featurize(rgb, hypotheses.boxes, frame.maps,
                                              getattr(frame, "depth", None))
        state.get_mutable_abstract_state(self._state).set_value(
            hypotheses.with_features(features))
        if self._latch and len(hypotheses):
            state.get_mutable_discrete_state(self._latched_state).SetAtIndex(0, 1.0)
