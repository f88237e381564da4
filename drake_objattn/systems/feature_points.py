"""FeaturePoints: the raw-pixel baseline's vision (Levine et al. 2016) as a Drake system."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from drake_objattn.systems.region_proposer import rgb_from_image


class FeaturePoints(LeafSystem):
    """rgb_image -> feature_points: the expected image positions of the frozen
    conv layers' 32 spatial-softmax channels (64 numbers in [-1, 1]).

    .. pydrake_system::

        name: FeaturePoints
        input_ports:
        - rgb_image
        output_ports:
        - feature_points
        - latched

    Sample-and-hold: a periodic unrestricted update at ``period`` (offset
    just after the camera's sample of the same tick) runs the network; the
    output is a state port. ``latch=True`` (the closed loop's setting, the
    timing of TaskAttention(latch=True)) holds the first frame's points for
    the rest of the episode and skips the network from then on; the policy
    is trained on the first frame's points of each condition
    (tasks/pour/gps.py). ``latched`` is 1 from then on (the CameraSampler
    stops rendering). `perception` is a perception.loaded_models.RawPixelPerception.
    """

    def __init__(self, *, perception, width: int, height: int, period: float,
                 offset: float = 1e-3, latch: bool = False):
        super().__init__()
        if period <= 0:
            raise ValueError(f"period={period!r} must be > 0")
        self._perception = perception
        self._size = (int(width), int(height))
        self._latch = bool(latch)
        self._rgb_port = self.DeclareAbstractInputPort(
            "rgb_image", AbstractValue.Make(ImageRgba8U(width, height)))
        self._points_state = self.DeclareDiscreteState(int(perception.feature_dim))
        self._latched_state = self.DeclareDiscreteState(1)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, offset, self._update)
        self._points_port = self.DeclareStateOutputPort("feature_points", self._points_state)
        self._latched_port = self.DeclareStateOutputPort("latched", self._latched_state)

    @staticmethod
    def AddToBuilder(*, builder, perception, camera_port, width, height, period,
                     name="feature_points", latch=False):
        system = builder.AddNamedSystem(
            name, FeaturePoints(perception=perception, width=width, height=height,
                                period=period, latch=latch))
        builder.Connect(camera_port, system.get_rgb_image_input_port())
        return system

    def get_rgb_image_input_port(self):
        return self._rgb_port

    def get_feature_points_output_port(self):
        return self._points_port

    def get_latched_output_port(self):
        return self._latched_port

    def _update(self, context, state):
        if self._latch and context.get_discrete_state(self._latched_state).GetAtIndex(0) > 0.5:
            return
        rgb = rgb_from_image(self._rgb_port.Eval(context), self._size)
        points = np.asarray(self._perception.feature_points(rgb), dtype=np.float64)
        state.get_mutable_discrete_state(self._points_state).SetFromVector(points)
        if self._latch:
            state.get_mutable_discrete_state(self._latched_state).SetAtIndex(0, 1.0)
