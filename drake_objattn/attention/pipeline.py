"""`objattn train-attention`: W from a few demonstrations (torch + h5py only).

Each control step of each demonstration is one training frame: the object
hypotheses (boxes g(o_i), features f(o_i)), the robot state s = (q, v, tool
position, tool velocity) and the target, the tool's next displacement. The
attention model predicts the target from s and the soft boxes nu_j; the
entropy term makes p(o|w_j) peaky (attention/model.py).
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np


def robot_state(episode) -> np.ndarray:
    """(T, 20): q, v, tool position, tool velocity."""
    return np.hstack([episode.q, episode.v, episode.ee_pos, episode.ee_vel])


def dataset_from_demos(paths) -> tuple:
    """(AttentionDataset, list of DemoSet) of all frames of the demo files."""
    from drake_objattn.attention.dataset import AttentionDataset
    from drake_objattn.attention.demo_reader import read_demos

    frames, sets = [], []
    for path in paths:
        demos = read_demos(path, load_rgb=False)
        sets.append(demos)
        for episode in demos.episodes:
            state = robot_state(episode)
            for t, hypotheses in enumerate(episode.hypotheses):
                frames.append((hypotheses, state[t], episode.next_ee_displacement[t]))
    common_featurizer_spec([demo_featurizer_spec(s.env_meta) for s in sets],
                           [s.path for s in sets])
    dim = sets[0].episodes[0].feature_dim if sets and sets[0].episodes else None
    return AttentionDataset.from_frames(frames, feature_dim=dim), sets


def demo_featurizer_spec(env_meta: dict) -> dict:
    """The f(o) a demo file was recorded with, from its env_meta (files from
    before it was recorded used the stride-16 shared f(o))."""
    from drake_objattn.perception.loaded_models import LEGACY_FEATURIZER_SPEC

    return dict(env_meta.get("featurizer") or LEGACY_FEATURIZER_SPEC)


def common_featurizer_spec(specs: list[dict], paths) -> dict:
    """The one f(o) of several demo files (ValueError naming them if they differ)."""
    distinct = {json.dumps(spec, sort_keys=True) for spec in specs}
    if len(distinct) != 1:
        raise ValueError(f"the demo files {[str(p) for p in paths]} were featurized "
                         f"differently ({sorted(distinct)}); collect them with one f(o)")
    return json.loads(distinct.pop())


def _demo_file_env_meta(path) -> dict:
    """env_meta of a demo file from its attributes alone (no episode is read);
    a file that is not a demo file gets read_demos' one-line error."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            return dict(json.loads(f["data"].attrs["env_args"]).get("env_meta", {}))
    except Exception:  # noqa: BLE001  (h5py/JSON raise many types; read_demos names the problem)
        from drake_objattn.attention.demo_reader import read_demos

        return read_demos(path, load_rgb=False).env_meta


def attention_featurizer_spec(model) -> dict:
    """The f(o) an attention file was trained on (legacy files: stride-16 shared)."""
    from drake_objattn.perception.loaded_models import LEGACY_FEATURIZER_SPEC

    return dict(model.extra.get("featurizer") or LEGACY_FEATURIZER_SPEC)


def perception_config_for(model, *, base=None):
    """The PerceptionConfig of the attention `model`'s run time: the f(o) it
    was trained on, reading depth when the file says so
    (AttentionConfig.depth_occlusion)."""
    from drake_objattn.perception.loaded_models import DEPTH_OCCLUSION, config_for_spec

    config = config_for_spec(attention_featurizer_spec(model), base)
    if getattr(model.config, "depth_occlusion", False):
        config = dataclasses.replace(config, **DEPTH_OCCLUSION)
    return config


def perception_for(model, *, base=None):
    """The Perception of `model`'s run time (perception_config_for)."""
    from drake_objattn.perception.loaded_models import Perception

    return Perception(perception_config_for(model, base=base))


#: Per process: attention file key (executor.file_key) -> (model, perception).
_LOADED: dict = {}


def attention_and_perception(attention_path, *, model=None, perception=None):
    """(attention model, its perception_for) of the file `attention_path`,
    loaded once per process (workers are kept: a file rewritten at the same
    path is reloaded). `model` (and `perception`): already built for that
    file, kept instead of loading it again."""
    from drake_objattn.attention.model import load_attention
    from drake_objattn.executor import file_key

    key = file_key(attention_path)
    if model is not None:
        _LOADED[key] = (model, perception or perception_for(model))
    if key not in _LOADED:
        loaded = load_attention(attention_path)
        _LOADED[key] = (loaded, perception_for(loaded))
    return _LOADED[key]


def perception_for_demos(demo_paths):
    """Perception whose f(o) is the one the demo files were recorded with."""
    from drake_objattn.perception.loaded_models import Perception, config_for_spec

    spec = common_featurizer_spec(
        [demo_featurizer_spec(_demo_file_env_meta(p)) for p in demo_paths], demo_paths)
    return Perception(config_for_spec(spec))


def feature_of_box(rgb: np.ndarray, box, *, perception) -> np.ndarray:
    """f(o) of one box of an RGB image (the init-from-one-crop feature), with
    the f(o) of `perception` (the demonstrations' own: `perception_for_demos`)."""
    box = np.asarray(box, dtype=np.float32).reshape(1, 4)
    maps = perception.backbone_maps(rgb)
    return perception.featurize(rgb, box, maps)[0]


#: beta of a newly trained attention file (AttentionConfig.objectness_prior).
#: Measured with attention/pour_brown.pt and the 12-position pour policy of
#: commit 2d2053e, 16 held-out positions per mug: plain table (7 mugs)
#: 111/112 pours with 0, 112/112 with 1 (tall_green 15 -> 16); our clutter
#: 48/48 both; the foreign meshes 42/48 both. Attention argmax accuracy, 50
#: scenes each, 0 -> 1: brown among the foreign meshes 45 -> 48, the other
#: four cells unchanged (49, 48, 48, 50).
DEFAULT_OBJECTNESS_PRIOR = 1.0

#: AttentionConfig.depth_occlusion of a newly trained file: the run-time
#: perception reads depth (perception.loaded_models.DEPTH_OCCLUSION); the
#: measurements are in docs/generalisation.md ("A mug behind a cereal box").
DEFAULT_DEPTH_OCCLUSION = True


def train_attention_from_demos(
    demo_paths,
    *,
    out: Path,
    vectors: int = 1,
    seed: int = 0,
    steps: int | None = None,
    init: Path | None = None,
    init_features: dict | None = None,
    vector_names: list[str] | None = None,
    num_threads: int = 1,
    progress: bool = True,
    objectness_prior: float | None = None,
    depth_occlusion: bool | None = None,
) -> dict:
    """Trains (or finetunes, with `init`) and saves the attention file. One
    torch thread by default: the model is tiny, and a second thread only
    waits on the other core (measured 4.5x slower with 2 under load).
    `objectness_prior`: AttentionConfig.objectness_prior of the file (None:
    DEFAULT_OBJECTNESS_PRIOR for a new file, the init file's when
    finetuning); training does not use it. `depth_occlusion`:
    AttentionConfig.depth_occlusion, likewise (None: DEFAULT_DEPTH_OCCLUSION
    or the init file's)."""
    import torch

    torch.set_num_threads(num_threads)
    from drake_objattn.attention.config import AttentionConfig
    from drake_objattn.attention.model import load_attention, save_attention
    from drake_objattn.attention.training import train_attention

    start = time.perf_counter()
    dataset, sets = dataset_from_demos(demo_paths)
    init_model = load_attention(init) if init is not None else None
    spec = demo_featurizer_spec(sets[0].env_meta)
    if init_model is not None and attention_featurizer_spec(init_model) != spec:
        raise ValueError(f"--init {init} was trained on f(o) {attention_featurizer_spec(init_model)}"
                         f", the demos were featurized with {spec}")
    if init_model is not None and init_model.config.num_vectors != vectors:
        raise ValueError(f"--init {init} has {init_model.config.num_vectors} vectors, "
                         f"--vectors is {vectors}")
    config = None if init_model is not None else AttentionConfig(
        num_vectors=vectors, feature_dim=dataset.feature_dim, state_dim=20, target_dim=3)
    checkpoint = Path(str(out) + ".checkpoint")
    model, history = train_attention(
        dataset, config, seed=seed, steps=steps, init_model=init_model,
        init_vectors=init_features, progress=progress, checkpoint_path=checkpoint, resume=True)
    if objectness_prior is None:
        objectness_prior = (init_model.config.objectness_prior if init_model is not None
                            else DEFAULT_OBJECTNESS_PRIOR)
    if depth_occlusion is None:
        depth_occlusion = (init_model.config.depth_occlusion if init_model is not None
                           else DEFAULT_DEPTH_OCCLUSION)
    model.config = dataclasses.replace(model.config, objectness_prior=float(objectness_prior),
                                       depth_occlusion=bool(depth_occlusion))
    names = vector_names or (init_model.extra.get("vector_names") if init_model else None) \
        or [f"vector{j}" for j in range(vectors)]
    summary = {
        "demos": [str(p) for p in demo_paths],
        "episodes": int(sum(len(s.episodes) for s in sets)),
        "frames": len(dataset),
        "vectors": vectors,
        "vector_names": list(names),
        "featurizer": spec,
        "seed": seed,
        "finetuned_from": str(init) if init else None,
        "train_s": round(time.perf_counter() - start, 1),
        "final": history[-1] if history else None,
        "w_norms": [float(v) for v in model.W.detach().norm(dim=1)],
    }
    save_attention(model, out, extra={"trained_by": "objattn train-attention", **summary})
    checkpoint.unlink(missing_ok=True)
    summary["out"] = str(out)
    return summary
