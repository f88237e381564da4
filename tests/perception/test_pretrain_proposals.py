"""`pretrain-proposals` end to end on a tiny set, and its guarantees."""

import json

import numpy as np
import pytest

from drake_objattn.cli import main
from drake_objattn.pretraining.pretrain_proposals import check_task_independent
from drake_objattn.perception.scene_shards import read_shard
from drake_objattn.perception.proposal_net import load_proposal_net
from drake_objattn.world.random_scenes import TASK_FAMILIES


def test_tiny_pretrain_run_writes_loadable_weights_and_resumes(tmp_path, capsys):
    out, data = tmp_path / "rpn.pt", tmp_path / "data"
    args = ["pretrain-proposals", "--out", str(out), "--data_dir", str(data), "--num_worlds", "1",
            "--frames_per_world", "3", "--epochs", "1", "--threads", "1", "--quiet", "--json"]
    assert main(args) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["frames"] == 3 and summary["boxes"] > 0
    net = load_proposal_net(out)
    assert net.extra["trained_by"] == "objattn pretrain-proposals"
    shards = sorted(data.glob("train_*/world_*.npz"))
    assert len(shards) == 1
    shard = read_shard(shards[0])
    assert shard.rgb.shape == (3, 240, 320, 3)
    assert all(set(f) == {"clutter"} for f in shard.families)  # task-independent
    mtime = shards[0].stat().st_mtime
    assert main(args) == 0  # resumes: the shard is reused, not re-rendered
    assert shards[0].stat().st_mtime == mtime


def test_task_objects_in_training_data_are_refused():
    check_task_independent([("clutter",), ()])
    for family in TASK_FAMILIES:
        with pytest.raises(ValueError, match=family):
            check_task_independent([("clutter",), ("clutter", family)])


def test_corrupt_shard_is_named(tmp_path):
    bad = tmp_path / "world_0000.npz"
    bad.write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(ValueError, match="world_0000.npz"):
        read_shard(bad)
    np.testing.assert_equal(bad.exists(), True)


def test_part_negatives_train_down_boxes_inside_an_object():
    """An anchor on the top half of an object is ignored by default (IoU
    0.5, between the thresholds) and a negative with part negatives; the
    whole-object anchor stays a positive, and a far anchor a negative."""
    import torch

    from drake_objattn.perception.proposal_config import ProposalConfig
    from drake_objattn.perception.proposal_training import label_anchors

    gt = torch.tensor([[100.0, 100.0, 140.0, 180.0]])
    anchors = torch.tensor([[100.0, 100.0, 140.0, 180.0],   # the object
                            [100.0, 100.0, 140.0, 140.0],   # its top half
                            [0.0, 0.0, 40.0, 40.0]])        # the table
    plain, _ = label_anchors(anchors, gt, ProposalConfig())
    parts, _ = label_anchors(anchors, gt, ProposalConfig(part_negative_inside=0.8))
    assert plain.tolist() == [1, -1, 0]
    assert parts.tolist() == [1, 0, 0]
    with pytest.raises(ValueError, match="part_negative_inside"):
        ProposalConfig(part_negative_inside=1.5)


def test_pretrain_labels_and_occluders_reach_the_weights(tmp_path, capsys):
    out, data = tmp_path / "rpn.pt", tmp_path / "data"
    args = ["pretrain-proposals", "--out", str(out), "--data_dir", str(data), "--num_worlds", "1",
            "--frames_per_world", "2", "--epochs", "1", "--threads", "1", "--quiet", "--json",
            "--part_negatives", "0.8", "--negative_iou", "0.25", "--occluders"]
    assert main(args) == 0
    net = load_proposal_net(out)
    assert net.config.part_negative_inside == 0.8 and net.config.negative_iou == 0.25
    assert net.extra["pretrain_config"]["occluders"] is True
    # Its own scene set (cartons) and its own resume file.
    assert len(list(data.glob("train_*/training_checkpoint_*.pt"))) == 1
    capsys.readouterr()
    assert main(args[:-5] + ["--part_negatives", "2"]) == 2
    assert "part_negative_inside" in capsys.readouterr().err
