"""CameraSampler: the head camera's colour image, sampled only while needed."""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U


class CameraSampler(LeafSystem):
    """rgb_image (rendered on demand) -> the image held since the last sample.

    .. pydrake_system::

        name: CameraSampler
        input_ports:
        - rgb_image
        - depth_image (with depth=True)
        - hold (optional)
        output_ports:
        - rgb_image
        - depth_image (with depth=True)

    The sample-and-hold of RgbdSensorDiscrete for the colour image alone: a
    periodic update at ``period`` (offset 0, so the same instants and the
    same pre-update plant state as the discrete sensor) copies the image. The
    discrete sensor renders colour, depth and label at every tick whether
    anything reads them or not; this renders the colour image only, and not
    at all once ``hold`` is 1 (the closed loop connects the RegionProposer's
    ``latched`` port: nu and f(o) are latched on the first frame with
    hypotheses, so later frames would be rendered for nobody). With ``hold``
    unconnected it samples at every tick. ``depth=True`` samples the depth
    image (ImageDepth32F) at the same instants, for a perception that reads
    depth.
    """

    def __init__(self, *, width: int, height: int, period: float, offset: float = 0.0,
                 depth: bool = False):
        super().__init__()
        if period <= 0:
            raise ValueError(f"period={period!r} must be > 0")
        self._period = float(period)
        self._rgb_in = self.DeclareAbstractInputPort(
            "rgb_image", AbstractValue.Make(ImageRgba8U(width, height)))
        self._depth_in = self._depth_state = self._depth_out = None
        if depth:
            self._depth_in = self.DeclareAbstractInputPort(
                "depth_image", AbstractValue.Make(ImageDepth32F(width, height)))
        self._hold = self.DeclareVectorInputPort("hold", 1)
        self._state = self.DeclareAbstractState(AbstractValue.Make(ImageRgba8U(width, height)))
        if depth:
            self._depth_state = self.DeclareAbstractState(
                AbstractValue.Make(ImageDepth32F(width, height)))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, offset, self._update)
        self._rgb_out = self.DeclareStateOutputPort("rgb_image", self._state)
        if depth:
            self._depth_out = self.DeclareStateOutputPort("depth_image", self._depth_state)

    def period(self) -> float:
        return self._period

    def get_rgb_image_input_port(self):
        return self._rgb_in

    def get_hold_input_port(self):
        return self._hold

    def get_depth_image_input_port(self):
        """None unless built with depth=True."""
        return self._depth_in

    def depth_image_output_port(self):
        """None unless built with depth=True."""
        return self._depth_out

    def color_image_output_port(self):
        return self._rgb_out

    def _update(self, context, state):
        if self._hold.HasValue(context) and self._hold.Eval(context)[0] > 0.5:
            return
        state.get_mutable_abstract_state(self._state).set_value(self._rgb_in.Eval(context))
        if self._depth_in is not None:
            state.get_mutable_abstract_state(self._depth_state).set_value(
                self._depth_in.Eval(context))
