"""A policy file loaded once, with everything it needs to act.

`load_policy_for(policy_path, scenario, attention=None)` reads the policy
file, checks it against the scenario (its task, the attention it needs or
refuses, the number of attention vectors), loads its attention model and
perception (or the raw-pixel perception its file carries) and returns one
`LoadedPolicy` that travels down to the rollouts. Rollout jobs carry file
paths only (any worker can run them); `loaded_policy(policy_path,
attention_path)` loads those once per process, and the value that
`load_policy_for` made in this process is found there too, so a serial run
reads every file once.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path


@dataclasses.dataclass(frozen=True)
class LoadedPolicy:
    """The policy network (`policy`: gps/policy_net's loaded file), its frozen
    attention W (`attention_model`, None without vision) and the perception
    that feeds it (the proposer and f(o), or a raw-pixel policy's conv
    layers; None for the no-vision baseline)."""

    policy_path: str
    attention_path: str | None
    policy: object
    attention_model: object | None
    perception: object | None

    @property
    def no_vision(self) -> bool:
        return self.policy.config.num_vectors == 0 and not self.policy.config.raw_pixels

    @property
    def raw_pixels(self) -> bool:
        return bool(self.policy.config.raw_pixels)


_LOADED: dict = {}  # per process: (policy file key, attention file key) -> LoadedPolicy


def beside_policy(path, policy_path) -> Path:
    """A relative attention path recorded at training time (relative to the
    project root, e.g. attention/pour_brown.pt) also works from another
    directory: tried as given, then from the policy file's project root."""
    path = Path(path)
    if path.is_absolute() or path.exists():
        return path
    candidate = Path(policy_path).resolve().parent.parent / path
    return candidate if candidate.exists() else path


def check_policy_task(policy, policy_path, scenario) -> None:
    """The policy file's task (extra["task"]; pour for files from before it
    was recorded) must be the scenario's."""
    task = policy.extra.get("task", "pour")
    if task != scenario.task:
        raise ValueError(f"{policy_path} is a {task} policy, the scenario is a {scenario.task} "
                         f"scenario; give a {task} --scenario_file (or a {scenario.task} policy)")


def policy_attention_path(policy, policy_path, attention) -> str | None:
    """The attention file a vision policy needs: `attention`, else the one its
    file names (None for a no-vision or raw-pixel policy, which refuse one)."""
    if policy.config.raw_pixels and attention is not None:
        raise ValueError(f"--attention {attention}: {policy_path} is a raw-pixel policy (it sees "
                         "the feature points of its own conv layers, no nu); leave --attention out")
    if policy.config.num_vectors == 0 and attention is not None:
        raise ValueError(f"--attention {attention}: {policy_path} is a no-vision policy (it sees "
                         "no attention box nu); leave --attention out")
    if policy.config.num_vectors == 0:
        return None
    attention = attention if attention is not None else policy.extra.get("gps", {}).get(
        "attention")
    if attention is None:
        raise ValueError(f"{policy_path}: the policy needs an attention file; pass --attention")
    return str(beside_policy(attention, policy_path))


def raw_pixel_perception(policy, policy_path):
    """The frozen conv layers a raw-pixel policy file carries (train-policy --rawpixels)."""
    from drake_objattn.perception.loaded_models import RawPixelPerception

    payload = policy.extra.get("rawpixels")
    if payload is None:
        raise ValueError(f"{policy_path}: a raw-pixel policy without its conv layers "
                         "(extra.rawpixels); retrain it with train-policy --rawpixels")
    return RawPixelPerception.from_payload(payload, f"{policy_path}: its raw-pixel model")


def _key(policy_path, attention_path) -> tuple:
    from drake_objattn.executor import file_key

    # Workers are kept between calls: a file rewritten at the same path is reloaded.
    return (file_key(str(policy_path)), file_key(attention_path))


def _load(policy_path: str, attention_path: str | None, policy=None, *,
          with_perception: bool = True) -> LoadedPolicy:
    from drake_objattn.gps.policy_net import load_policy

    policy = policy if policy is not None else load_policy(policy_path)
    if attention_path is not None and not with_perception:
        from drake_objattn.attention.model import load_attention

        model, perception = load_attention(attention_path), None
    elif attention_path is not None:
        from drake_objattn.attention.pipeline import attention_and_perception

        model, perception = attention_and_perception(attention_path)
    elif policy.config.raw_pixels:
        model, perception = None, raw_pixel_perception(policy, policy_path)
    else:
        model, perception = None, None
    return LoadedPolicy(str(policy_path), attention_path, policy, model, perception)


def loaded_policy(policy_path, attention_path) -> LoadedPolicy:
    """The LoadedPolicy of these two files, loaded once per process (no checks
    beyond the files' own: a rollout job's files were checked by
    `load_policy_for` where the job was made)."""
    key = _key(policy_path, attention_path)
    if key not in _LOADED:
        _LOADED[key] = _load(str(policy_path), attention_path)
    return _LOADED[key]


def load_policy_for(policy_path, scenario, attention=None, *,
                    with_perception: bool = True) -> LoadedPolicy:
    """The policy file at `policy_path` with its attention (`attention`, else
    the one the file names) and perception, checked against `scenario`
    (ValueError naming the file and the problem). `with_perception=False`
    (the rollouts run in workers, which load their own): the attention's
    perception is not loaded here (`perception` None), and nothing is kept
    for this process's rollouts."""
    from drake_objattn.gps.policy_net import load_policy

    policy = load_policy(policy_path)
    check_policy_task(policy, policy_path, scenario)
    attention_path = policy_attention_path(policy, policy_path, attention)
    if policy.config.raw_pixels:
        raw_pixel_perception(policy, policy_path)  # a bad copy fails here, before any rollout
    key = _key(policy_path, attention_path)
    loaded = _LOADED.get(key) or _load(str(policy_path), attention_path, policy,
                                       with_perception=with_perception)
    if loaded.attention_model is not None:
        vectors = loaded.attention_model.config.num_vectors
        if vectors != policy.config.num_vectors:
            raise ValueError(f"attention file {attention_path} has {vectors} vector(s); the "
                             f"policy {policy_path} was trained on {policy.config.num_vectors}")
    if with_perception or attention_path is None:
        _LOADED[key] = loaded
    return loaded
