"""The keys robomimic's tools look for in a demo file, beyond the
observations: per-step rewards and dones, and the train/valid filter keys
under mask/.

Rewards are sparse (robomimic's convention for its sparse-reward datasets):
the demonstrations are the expert's, judged once at their end by the
task's success check (tasks/collect_demos.py records attrs["success"]); an
episode without that attr has zero rewards. Dones are 1 at the last step.
The filter keys hold demo names as bytes: valid is every tenth demo (demo_9,
demo_19, ...) or, with fewer than ten, the last one (none for a single demo);
train holds the others.
"""

from __future__ import annotations

import h5py
import numpy as np


def sparse_rewards(num_steps: int, attrs: dict) -> np.ndarray:
    """(T,) float64: 0, and 1 at the last step when attrs["success"] is true."""
    rewards = np.zeros(num_steps, np.float64)
    rewards[-1] = 1.0 if attrs.get("success") is True else 0.0
    return rewards


def last_step_dones(num_steps: int) -> np.ndarray:
    """(T,) int64: 1 at the last step, else 0."""
    dones = np.zeros(num_steps, np.int64)
    dones[-1] = 1
    return dones


def train_valid_split(count: int) -> tuple[list[str], list[str]]:
    """(train, valid) demo names of a file of `count` demos (mask/ filter
    keys): valid is every tenth demo (demo_9, demo_19, ...), or the last one
    when there are fewer than ten (none for a single demo)."""
    names = [f"demo_{k}" for k in range(count)]
    valid = names[9::10] if count >= 10 else names[-1:] if count > 1 else []
    return [n for n in names if n not in valid], valid


def write_masks(file: h5py.File, count: int) -> None:
    mask = file.create_group("mask")
    for key, names in zip(("train", "valid"), train_valid_split(count)):
        mask.create_dataset(key, data=np.array(names, dtype="S"))
