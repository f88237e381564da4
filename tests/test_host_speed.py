"""The host's speed reference printed beside the speed benchmarks
(drake_objattn/host_speed.py)."""

import pytest
import torch

from drake_objattn.host_speed import reference_ms


def test_the_reference_times_both_workloads_and_restores_torchs_threads():
    threads = torch.get_num_threads()
    ref = reference_ms(repeats=2)
    assert set(ref) == {"python_loop_ms", "matmul_ms"}
    assert all(0.0 < v < 60_000.0 for v in ref.values()), ref
    assert torch.get_num_threads() == threads


@pytest.mark.parametrize("repeats", [0, -1, 1.5])
def test_bad_repeats_are_refused_by_name(repeats):
    with pytest.raises(ValueError, match="repeats="):
        reference_ms(repeats=repeats)
