"""Evaluation cells: k/n with a Wilson 95 % interval and the almond means."""

import numpy as np
import pytest

from drake_objattn.tasks.evaluate_policy import success_cell, wilson_interval


def test_wilson_interval_matches_published_values():
    # Wilson (1927) / Newcombe (1998): 8/8 -> [0.676, 1], 4/8 -> [0.215, 0.785], 0/10 -> [0, 0.278]
    np.testing.assert_allclose(wilson_interval(8, 8), [0.6756, 1.0], atol=1e-4)
    np.testing.assert_allclose(wilson_interval(4, 8), [0.2152, 0.7848], atol=1e-4)
    np.testing.assert_allclose(wilson_interval(0, 10), [0.0, 0.2775], atol=1e-4)
    with pytest.raises(ValueError, match="n=0"):
        wilson_interval(0, 0)


def test_success_cell_counts_and_means():
    rows = [dict(success=True, in_mug=7, spilled=1, in_bottle=0),
            dict(success=False, in_mug=1, spilled=6, in_bottle=1),
            dict(success=True, in_mug=4, spilled=0, in_bottle=4)]
    cell = success_cell(rows)
    assert (cell["k"], cell["n"]) == (2, 3)
    assert cell["ci95"] == wilson_interval(2, 3)
    assert (cell["in_mug_mean"], cell["spilled_mean"], cell["in_bottle_mean"]) == (4.0, 2.33, 1.67)
