"""PolicyAdapter: a shipped policy file run on the environment's observations.

The closed loop's PolicyMlp reads, at each control tick (PolicyMlp's
offset after it, where the environment's observations are taken):

* robot_features = RobotFeatures(arm state): (q, v, tool position, tool
  velocity), 20 numbers. The adapter evaluates its own RobotFeatures
  system, on the same arm model, at the observation's (arm_q, arm_v).
* nu: TaskAttention's output, updated at its own offset (just before the
  policy's) from the hypotheses of the camera's latest frame (10 Hz).
  - obs_mode "attention": the observation's ``attention`` is that very nu
    (the environment runs the closed loop's perception chain): the adapter
    passes its boxes on.
  - obs_mode "rgbd" (or "rgb" for a perception that reads colour only): the
    adapter runs the same chain on the observation's ``head_rgb`` and
    ``head_depth`` (the frame the closed loop's perception reads at that
    tick): Perception.hypotheses (RegionProposer + ObjectFeaturizer of
    one tick) and TaskAttention.attend, with the closed loop's latch (the
    pour: nu held from the first frame with hypotheses) or the sweep's hold
    rule (systems/task_attention.SWEEP_HOLD_BELOW).

So the torques are the closed loop's, and a policy run through the
environment gives `objattn evaluate`'s outcome at the same layout
(tests/test_envs.py checks the pour at 4 placements, the sweep at one). Raw-pixel policies are not
adapted (their FeaturePoints latch is another chain).
"""

from __future__ import annotations

import numpy as np

from drake_objattn.errors import UserError


class PolicyAdapter:
    """observation -> the 7 torques the closed loop's PolicyMlp would command."""

    def __init__(self, policy_path, env, *, attention=None):
        from drake_objattn.gps.policy_net import load_policy
        from drake_objattn.systems.robot_features import RobotFeatures
        from drake_objattn.tasks.loaded_policy import policy_attention_path

        env = env.unwrapped
        self.policy = load_policy(policy_path)
        task = self.policy.extra.get("task", "pour")
        if task != env.args.task:
            raise UserError(f"{policy_path} is a {task} policy; the environment runs the "
                            f"{env.args.task}")
        if self.policy.config.raw_pixels:
            raise UserError(f"{policy_path} is a raw-pixel policy: its feature points are not "
                            "in the observation; use objattn evaluate for it")
        self._m = int(self.policy.config.num_vectors)
        from drake_objattn.world.counterbalance import make_counterbalance_plant

        # The arm model of the closed loop's RobotFeatures (RobotFeatures.AddToBuilder).
        arm_model, pr2 = make_counterbalance_plant(env.episode_scenario, payload=False)
        self._features = RobotFeatures(arm_model=arm_model, pr2=pr2)
        self._features_context = self._features.CreateDefaultContext()
        self._attend = None
        if self._m and env.args.obs_mode == "attention":
            if env.observation_space["attention"].shape[0] != self._m:
                raise UserError(f"the environment's attention has "
                                f"{env.observation_space['attention'].shape[0]} vector(s); "
                                f"{policy_path} was trained on {self._m}")
        elif self._m:
            self._attend = _FrameAttention(
                policy_attention_path(self.policy, policy_path, attention), env, self._m)
        self.reset()

    def reset(self) -> None:
        """Forget the latched nu (call at each episode's reset)."""
        if self._attend is not None:
            self._attend.reset()

    def robot_features(self, obs) -> np.ndarray:
        x = np.concatenate([obs["arm_q"], obs["arm_v"]])
        self._features.get_arm_state_input_port().FixValue(self._features_context, x)
        return np.asarray(self._features.get_robot_features_output_port().Eval(
            self._features_context))

    def nu(self, obs) -> np.ndarray:
        """(M, 5) nu the policy reads at this observation."""
        if not self._m:
            return np.zeros((0, 5), np.float32)
        if self._attend is None:
            return np.asarray(obs["attention"], np.float32).reshape(self._m, 5)
        return self._attend(obs["head_rgb"], obs.get("head_depth"))

    def __call__(self, obs) -> np.ndarray:
        nu = self.nu(obs)
        return self.policy.act(self.robot_features(obs), nu[:, :4])


class _FrameAttention:
    """TaskAttention on the observation's frames, with the closed loop's latch or hold."""

    def __init__(self, attention_path, env, m: int):
        from drake_objattn.attention.pipeline import attention_and_perception
        from drake_objattn.envs.station import sweep_hold_below
        from drake_objattn.systems.task_attention import TaskAttention
        from drake_objattn.timing import CONTROL_DT

        model, self._perception = attention_and_perception(attention_path)
        if model.config.num_vectors != m:
            raise UserError(f"attention file {attention_path} has {model.config.num_vectors} "
                            f"vector(s); the policy was trained on {m}")
        self._depth = bool(self._perception.uses_depth)
        if self._depth and env.args.obs_mode != "rgbd":
            raise UserError(f"attention file {attention_path}: its perception reads depth, "
                            "which an RGB observation lacks; make the environment with "
                            f"obs_mode='rgbd' (or obs_mode='attention', "
                            f"attention='{attention_path}')")
        info = env.observation_space["head_rgb"].shape
        scenario = env.episode_scenario
        self._latch = scenario.task != "sweep"
        self._hold_below = sweep_hold_below(scenario, env.args.hold_below)
        self._system = TaskAttention(model=model, width=info[1], height=info[0],
                                     period=CONTROL_DT)
        self._m = m
        self.reset()

    def reset(self) -> None:
        self._nu = np.zeros((self._m, 5), np.float32)
        self._confident = np.zeros(self._m, bool)
        self._latched = False
        self._frame = self._hypotheses = None

    def __call__(self, rgb, depth=None) -> np.ndarray:
        from drake_objattn.systems.task_attention import hold_confident

        if self._latched:
            return self._nu
        if self._frame is None or not np.array_equal(rgb, self._frame):  # a new camera frame
            self._frame = np.array(rgb, copy=True)
            self._hypotheses = self._perception.hypotheses(
                self._frame, np.array(depth, np.float32) if self._depth else None)
        hypotheses = self._hypotheses
        nu, _ = self._system.attend(hypotheses)
        if self._hold_below is not None:
            nu, self._confident = hold_confident(self._nu, self._confident, nu, self._hold_below,
                                                 has_hypotheses=len(hypotheses) > 0)
        self._nu = np.asarray(nu, np.float32).reshape(self._m, 5)
        self._latched = self._latch and len(hypotheses) > 0
        return self._nu
