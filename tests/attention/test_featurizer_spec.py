"""The f(o) an attention was trained on travels with it (demos -> attention
file -> every Perception that runs it)."""

import pytest

from drake_objattn.attention.config import AttentionConfig
from drake_objattn.attention.model import TaskAttentionModel
from drake_objattn.attention.pipeline import attention_featurizer_spec
from drake_objattn.perception.loaded_models import (
    LEGACY_FEATURIZER_SPEC,
    PerceptionConfig,
    config_for_spec,
    featurizer_spec,
)

CONTEXT = {"mode": "context", "stages": ["head"], "crop_size": 160, "context": 1.3}


def test_spec_round_trips_through_the_perception_config():
    config = config_for_spec(CONTEXT)
    assert (config.feature_mode, config.feature_stages) == ("context", ["head"])
    assert (config.feature_crop_size, config.feature_context) == (160, 1.3)
    assert featurizer_spec(config) == CONTEXT
    # the other settings (threads, precision, proposer) are kept from the base
    base = PerceptionConfig(num_threads=2, bf16=False)
    assert config_for_spec(CONTEXT, base).num_threads == 2


def test_files_without_a_spec_are_the_stride16_shared_features():
    config = config_for_spec(None)
    assert featurizer_spec(config) == LEGACY_FEATURIZER_SPEC == {"mode": "shared", "stages": [16]}
    model = TaskAttentionModel(AttentionConfig())
    assert attention_featurizer_spec(model) == LEGACY_FEATURIZER_SPEC
    model.extra = {"featurizer": CONTEXT}
    assert attention_featurizer_spec(model) == CONTEXT


def test_an_unknown_spec_key_is_named():
    with pytest.raises(ValueError, match="unknown keys.*'size'"):
        config_for_spec({**CONTEXT, "size": 3})
