"""TabletopEnv: one task of the paper (the pour or the sweep) as a Gymnasium
environment, on the Diagram the closed loop builds, the policy cut out
(envs/station.py).

* observation (Dict): ``head_rgb`` the head camera's latest frame, (H, W, 3)
  uint8, sampled at the camera's rate (10 Hz, every other step) as the
  closed loop's perception samples it; ``arm_q`` and ``arm_v`` the 7 arm
  joints' positions [rad] and velocities [rad/s] (the plant's arm state, the
  input of the closed loop's RobotFeatures); with ``obs_mode="rgbd"`` also
  ``head_depth``, (H, W) float32 depth [m] of the same frame; with
  ``obs_mode="attention"``
  also ``attention``, (M, 5) float32: the TaskAttention nu of the given
  attention file, per vector the attended box (x0, y0, x1, y1, normalised
  to [0, 1] by the image size) and its probability.
* action: the 7 arm torques [N m], in +/- the arm's effort limits (the
  bounds TorqueOutput clips to; a non-finite action zeroes the actuation and
  terminates the episode, as TorqueOutput does).
* steps: one per control tick (timing.CONTROL_DT, 0.05 s). The first
  observation is at PolicyMlp's offset after t = 0 (action_hold.POLICY_OFFSET),
  each step holds its action until the next tick, and the last step ends at
  the episode's duration: the instants at which the closed loop's policy
  reads the robot and sets its torques.
* reward: progress on the task's outcome, so that the return is the
  outcome: pour, the change of (almonds in the mug - almonds spilled) over
  the step (the return is in_mug - spilled, > 0 exactly on success); sweep,
  the change of the indicator "the orange is in the dustpan" (the return is
  1 on success, else 0).
* terminated at the task's end: its horizon (timing.EPISODE_S, where
  `objattn evaluate` judges it), or a non-finite action, or a simulation
  that went non-finite (info["diverged"]); truncated at a shorter
  `duration`. info always holds the outcome at the step's end
  (tasks/pour/success.py counts, or tasks/sweep/success.py), its
  ``success``, the simulated ``time`` and the ``layout``.

Layouts: `placement=k` is held-out layout k of `objattn evaluate` (the
same draw: tasks/pour/conditions.heldout_positions, tasks/sweep/conditions.
heldout_poses); `placement=None` draws each episode's layout uniformly over
the scenario's regions from the environment's seeded generator (reset's
seed). `reset(options={"placement": k})` overrides it for one episode.

The Drake Simulator is built once; a reset restores the default context and
moves the free target objects to the episode's layout. A scenario whose
other objects would be redrawn around the target (clutter, placements with
a region or variant choices, welded targets) is rebuilt at each new layout
instead.
"""

from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium import spaces

from drake_objattn.envs.arguments import check_env_args, check_placement, check_seed
from drake_objattn.errors import UserError


class TabletopEnv(gymnasium.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, task: str = "pour", scenario_file=None, placement: int | None = None,
                 obs_mode: str = "rgb", attention=None, render_mode: str | None = None,
                 duration: float | None = None, hold_below: float | None = None, **unknown):
        if unknown:
            hint = " (a seed goes to reset(seed=...))" if "seed" in unknown else ""
            raise UserError(f"drake_objattn/{str(task).capitalize()}-v0: unknown argument(s) "
                            f"{sorted(unknown)}{hint}; the arguments are scenario_file, "
                            "placement, obs_mode, attention, render_mode, duration, hold_below")
        self.args = check_env_args(task=task, scenario_file=scenario_file, placement=placement,
                                   obs_mode=obs_mode, attention=attention,
                                   render_mode=render_mode, duration=duration,
                                   hold_below=hold_below)
        self._where = f"drake_objattn/{task.capitalize()}-v0"
        from drake_objattn.envs import layouts
        from drake_objattn.scenario import load_scenario
        from drake_objattn.tasks.scenario_checks import check_task_scenario

        scenario = load_scenario(filename=self.args.scenario_file)
        if scenario.task != task:
            raise UserError(f"{self._where}: scenario_file {self.args.scenario_file} is a "
                            f"{scenario.task} scenario; give a {task} one")
        try:
            check_task_scenario(scenario)
        except ValueError as e:
            raise UserError(f"{self._where}: scenario_file {self.args.scenario_file}: {e}") from None
        self.scenario = scenario  # as loaded; each episode fixes its layout in a copy
        self.render_mode = self.args.render_mode
        self._layouts = layouts.Layouts(scenario)
        self._model = None
        if self.args.attention is not None:
            from drake_objattn.attention.pipeline import attention_and_perception

            self._model = attention_and_perception(str(self.args.attention))
        self._built_for = None
        self._build(self._layouts.heldout(self.args.placement or 0))
        info = self._station.camera_info
        limits = np.asarray(self._station.torque_output.effort_limits, dtype=np.float64)
        self.action_space = spaces.Box(-limits, limits, dtype=np.float64)
        obs = {"head_rgb": spaces.Box(0, 255, (info.height(), info.width(), 3), np.uint8),
               "arm_q": spaces.Box(-np.inf, np.inf, (7,), np.float64),
               "arm_v": spaces.Box(-np.inf, np.inf, (7,), np.float64)}
        if self.args.obs_mode == "rgbd":
            obs["head_depth"] = spaces.Box(0.0, np.inf, (info.height(), info.width()),
                                           np.float32)
        if self._station.attention is not None:
            m = self._station.attention.num_vectors
            obs["attention"] = spaces.Box(-np.inf, np.inf, (m, 5), np.float32)
        self.observation_space = spaces.Dict(obs)
        self._obs = None

    # -- building and resetting ------------------------------------------------

    def _build(self, layout: dict) -> None:
        from pydrake.systems.analysis import Simulator

        from drake_objattn.envs.station import make_env_station

        model, perception = self._model or (None, None)
        self.episode_scenario = self._layouts.scenario(layout)
        self._station = make_env_station(self.episode_scenario, perception=perception,
                                         attention_model=model, hold_below=self.args.hold_below,
                                         depth=self.args.obs_mode == "rgbd")
        self._simulator = Simulator(self._station.diagram)
        self._context = self._simulator.get_mutable_context()
        self._plant_context = self._station.plant.GetMyMutableContextFromRoot(self._context)
        self._built_for = layout

    def _restore(self, layout: dict) -> None:
        """The default context with the target objects at `layout`."""
        station = self._station
        station.diagram.SetDefaultContext(self._context)
        self._context.SetTime(0.0)
        for name, pose in self._layouts.poses(layout, station.world).items():
            station.plant.SetFreeBodyPose(self._plant_context, station.world.objects[name].body,
                                          pose)
        self.episode_scenario = self._layouts.scenario(layout)

    def reset(self, *, seed=None, options=None):
        seed = check_seed(seed, self._where)
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - {"placement"})
        if unknown:
            raise UserError(f"{self._where}: reset option(s) {unknown} unknown; the one option "
                            "is 'placement'")
        placement = check_placement(options.get("placement", self.args.placement), self._where,
                                    "options['placement']" if "placement" in options
                                    else "placement")
        layout = (self._layouts.heldout(placement) if placement is not None
                  else self._layouts.draw(self.np_random))
        if layout != self._built_for and not self._layouts.movable:
            self._build(layout)
        else:
            self._restore(layout)
        from drake_objattn.envs.action_hold import POLICY_OFFSET
        from drake_objattn.envs.outcome import Judge

        self._judge = Judge(self.episode_scenario, self._station.plant, self._station.world)
        self._layout = layout
        self._step = 0
        self._set_action(np.zeros(7))
        self._simulator.Initialize()
        self._simulator.AdvanceTo(POLICY_OFFSET)
        self._outcome = self._judge(self._plant_context)
        self._obs = self._observe()
        return self._obs, self._info(diverged=False)

    # -- stepping --------------------------------------------------------------

    def _set_action(self, action) -> None:
        self._station.action_hold.get_action_input_port().FixValue(
            self._station.action_hold.GetMyMutableContextFromRoot(self._context),
            np.asarray(action, dtype=np.float64))

    def step_end(self, k: int) -> float:
        """Simulated time at the end of step k (from 0): the next control
        tick at PolicyMlp's offset, or the duration."""
        from drake_objattn.envs.action_hold import POLICY_OFFSET
        from drake_objattn.timing import CONTROL_DT

        return min(POLICY_OFFSET + (k + 1) * CONTROL_DT, self.args.duration)

    def step(self, action):
        if self._obs is None:
            raise UserError(f"{self._where}: call reset() before step()")
        action = np.asarray(action, dtype=np.float64).reshape(-1)
        if action.shape != (7,):
            raise UserError(f"{self._where}: action of shape {action.shape} must hold the 7 "
                            "arm torques")
        from pydrake.systems.analysis import SimulatorStatus

        from drake_objattn.timing import EPISODE_S

        self._set_action(action)
        end = self.step_end(self._step)
        diverged = False
        try:
            status = self._simulator.AdvanceTo(end)
            stopped = status.reason() == SimulatorStatus.ReturnReason.kReachedTerminationCondition
        except RuntimeError as error:  # a simulation gone non-finite: a failed episode
            if "non-finite" not in str(error):
                raise
            diverged = stopped = True
        self._step += 1
        before = self._outcome
        self._outcome = self._judge(self._plant_context) if not diverged else None
        reward = 0.0 if diverged else self._judge.reward(before, self._outcome)
        at_end = end >= self.args.duration
        terminated = bool(stopped or (at_end and self.args.duration >= EPISODE_S))
        truncated = bool(at_end and not terminated)
        self._obs = self._observe()
        return self._obs, float(reward), terminated, truncated, self._info(diverged)

    # -- reading ---------------------------------------------------------------

    def _observe(self) -> dict:
        from drake_objattn.systems.region_proposer import depth_from_image, rgb_from_image

        station, context = self._station, self._context
        size = (station.camera_info.width(), station.camera_info.height())
        sampler_context = station.sampler.GetMyContextFromRoot(context)
        image = station.sampler.color_image_output_port().Eval(sampler_context)
        arm = station.plant.get_state_output_port(station.world.pr2.arm_instance).Eval(
            self._plant_context)
        obs = {"head_rgb": rgb_from_image(image, size).copy(),
               "arm_q": np.array(arm[:7], dtype=np.float64),
               "arm_v": np.array(arm[7:], dtype=np.float64)}
        if self.args.obs_mode == "rgbd":
            obs["head_depth"] = depth_from_image(
                station.sampler.depth_image_output_port().Eval(sampler_context), size)
        if station.attention is not None:
            nu = station.attention.get_nu_output_port().Eval(
                station.attention.GetMyContextFromRoot(context))
            obs["attention"] = np.asarray(nu, dtype=np.float32).reshape(-1, 5)
        return obs

    def _info(self, diverged: bool) -> dict:
        outcome = ({"success": False, "diverged": True} if diverged
                   else {**self._outcome, "diverged": False})
        return {**outcome, "time": round(float(self._context.get_time()), 6),
                "step": self._step, "layout": {k: list(v) for k, v in self._layout.items()}}

    def render(self):
        if self.render_mode != "rgb_array" or self._obs is None:
            return None
        return self._obs["head_rgb"].copy()

    def close(self):
        self._obs = None
