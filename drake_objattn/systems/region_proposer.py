"""RegionProposer: the task-independent meta-attention as a Drake system."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U

from drake_objattn.perception.hypotheses import ObjectHypotheses


class BackboneMaps:
    """The backbone's feature maps of one frame (an opaque dict of tensors),
    passed to the ObjectFeaturizer so the frame is not run twice, with the
    frame's depth image when the perception reads depth. A value: made
    once per frame and never changed, so copies share it (Drake copies the
    diagram's abstract state at every unrestricted update, 20 a simulated
    second in the closed loop; a deep copy of the maps and the depth image
    each time)."""

    def __init__(self, maps: dict | None = None, time: float = -1.0,
                 depth: np.ndarray | None = None):
        self.maps = maps or {}
        self.time = time
        self.depth = depth

    def __deepcopy__(self, memo):
        return self


class RegionProposer(LeafSystem):
    """rgb_image -> object hypotheses o_i (boxes g(o_i), objectness scores).

    .. pydrake_system::

        name: RegionProposer
        input_ports:
        - rgb_image
        - depth_image (optional)
        output_ports:
        - object_hypotheses
        - backbone_maps
        - latched

    Sample-and-hold: a periodic unrestricted update at ``period`` (offset by
    ``offset`` so that it runs just after the camera's own sample at the same
    tick) runs the backbone and the proposal head; both outputs are state
    output ports (no direct feedthrough). ``object_hypotheses`` carries
    ObjectHypotheses with features of dimension 0 (the ObjectFeaturizer adds
    f(o_i)); N = 0 is a normal output. ``depth_image`` (ImageDepth32F,
    metres) is read only when the perception uses depth
    (perception/occlusion.py), and must then be connected.

    ``latch=True`` (the closed loop's setting, where the ObjectFeaturizer
    and TaskAttention latch on the first frame with hypotheses) holds the
    first frame's hypotheses and skips the backbone from then on; its
    ``latched`` port (1 from then on) tells the CameraSampler to stop
    rendering.
    """

    def __init__(self, *, perception, width: int, height: int, period: float,
                 offset: float = 1e-3, latch: bool = False):
        super().__init__()
        if period <= 0:
            raise ValueError(f"period={period!r} must be > 0")
        self._perception = perception
        self._size = (int(width), int(height))
        self._rgb_port = self.DeclareAbstractInputPort(
            "rgb_image", AbstractValue.Make(ImageRgba8U(width, height)))
        self._depth_port = self.DeclareAbstractInputPort(
            "depth_image", AbstractValue.Make(ImageDepth32F(width, height)))
        self._hypotheses_state = self.DeclareAbstractState(
            AbstractValue.Make(ObjectHypotheses.empty(self._size)))
        self._maps_state = self.DeclareAbstractState(AbstractValue.Make(BackboneMaps()))
        self._latch = bool(latch)
        self._latched_state = self.DeclareDiscreteState(1)  # 1 once hypotheses are held
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, offset, self._update)
        self._hypotheses_port = self.DeclareStateOutputPort(
            "object_hypotheses", self._hypotheses_state)
        self._maps_port = self.DeclareStateOutputPort("backbone_maps", self._maps_state)
        self._latched_port = self.DeclareStateOutputPort("latched", self._latched_state)

    @staticmethod
    def AddToBuilder(*, builder, perception, camera_port, width, height, period,
                     name="region_proposer", latch=False, depth_port=None):
        system = builder.AddNamedSystem(
            name, RegionProposer(perception=perception, width=width, height=height,
                                 period=period, latch=latch))
        builder.Connect(camera_port, system.get_rgb_image_input_port())
        if depth_port is not None:
            builder.Connect(depth_port, system.get_depth_image_input_port())
        return system

    def get_rgb_image_input_port(self):
        return self._rgb_port

    def get_depth_image_input_port(self):
        return self._depth_port

    def get_object_hypotheses_output_port(self):
        return self._hypotheses_port

    def get_backbone_maps_output_port(self):
        return self._maps_port

    def get_latched_output_port(self):
        return self._latched_port

    def _update(self, context, state):
        if self._latch and context.get_discrete_state(self._latched_state).GetAtIndex(0) > 0.5:
            return
        rgb = rgb_from_image(self._rgb_port.Eval(context), self._size)
        depth = None
        if getattr(self._perception, "uses_depth", False):
            if not self._depth_port.HasValue(context):
                raise ValueError("RegionProposer: the perception reads depth but its "
                                 "depth_image input is not connected")
            depth = depth_from_image(self._depth_port.Eval(context), self._size)
        maps = self._perception.backbone_maps(rgb)
        boxes, scores = self._perception.propose(maps, self._size, depth)
        hypotheses = ObjectHypotheses(boxes, scores, np.zeros((len(boxes), 0)), self._size)
        state.get_mutable_abstract_state(self._hypotheses_state).set_value(hypotheses)
        state.get_mutable_abstract_state(self._maps_state).set_value(
            BackboneMaps(maps, context.get_time(), depth))
        if self._latch and len(boxes):
            state.get_mutable_discrete_state(self._latched_state).SetAtIndex(0, 1.0)


def rgb_from_image(image, size: tuple[int, int]) -> np.ndarray:
    """(H, W, 3) uint8 view of a Drake ImageRgba8U, checking its size."""
    width, height = size
    if image.width() != width or image.height() != height:
        raise ValueError(f"rgb_image is {image.width()}x{image.height()}, "
                         f"expected {width}x{height}")
    return np.ascontiguousarray(image.data[..., :3])


def depth_from_image(image, size: tuple[int, int]) -> np.ndarray:
    """(H, W) float32 copy [m] of a Drake ImageDepth32F, checking its size."""
    width, height = size
    if image.width() != width or image.height() != height:
        raise ValueError(f"depth_image is {image.width()}x{image.height()}, "
                         f"expected {width}x{height}")
    return np.array(image.data[..., 0], dtype=np.float32, copy=True)
