"""SweepTaskState: the plant's state -> the sweep's GPS task state x
(tasks/sweep/task_state.py: the arm, the orange's centre and velocity, the
dustpan's pose), the input of the object-state LinearGaussianController."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem


class SweepTaskState(LeafSystem):
    """plant_state -> task_state.

    .. pydrake_system::

        name: SweepTaskState
        input_ports:
        - plant_state
        output_ports:
        - task_state

    ``plant_state`` is the whole plant's (positions, velocities) vector
    (MultibodyPlant.get_state_output_port()); the output is computed on a
    scratch context of `plant` (direct feedthrough). Training-time ground
    truth: only the local controllers read it. `reader` turns a plant
    context into x (tasks/sweep/task_state.TaskStateReader: its `read`),
    `num_states` is x's size.
    """

    def __init__(self, *, plant, reader, num_states: int):
        super().__init__()
        self._plant = plant
        self._reader = reader
        self._scratch = plant.CreateDefaultContext()
        n = plant.num_multibody_states()
        self._input = self.DeclareVectorInputPort("plant_state", n)
        self.DeclareVectorOutputPort("task_state", int(num_states), self._calc)

    def get_plant_state_input_port(self):
        return self._input

    def _calc(self, context, output: BasicVector):
        self._plant.SetPositionsAndVelocities(self._scratch,
                                              np.asarray(self._input.Eval(context), float))
        output.SetFromVector(self._reader.read(self._scratch))
