"""Evaluation cells: k/n with a Wilson 95 % interval and the almond means."""

import numpy as np
import pytest

from drake_objattn.tasks.success_cells import success_cell, wilson_interval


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


def test_a_diverged_rollout_is_a_failure_left_out_of_the_means():
    from drake_objattn.tasks.success_cells import diverged_outcome

    nan = RuntimeError("SceneGraph encountered a non-finite value (e.g., NaN or infinity) on a "
                       "pose input port.")
    rows = [dict(success=True, in_mug=7, spilled=1, in_bottle=0),
            diverged_outcome("pour", nan),
            dict(success=True, in_mug=5, spilled=1, in_bottle=2)]
    assert rows[1]["diverged"] and not rows[1]["success"] and rows[1]["in_mug"] is None
    assert "non-finite" in rows[1]["error"]
    cell = success_cell(rows)
    assert (cell["k"], cell["n"], cell["diverged"]) == (2, 3, 1)
    assert (cell["in_mug_mean"], cell["spilled_mean"], cell["in_bottle_mean"]) == (6.0, 1.0, 1.0)
    assert "diverged" not in success_cell([rows[0], rows[2]])
    assert set(diverged_outcome("sweep", nan)) == {"success", "diverged", "error"}


def test_run_rollout_job_turns_a_non_finite_simulation_into_a_diverged_row(monkeypatch):
    """Only the non-finite error becomes a row; any other error still raises."""
    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks import rollout as ep

    from conftest import DIAGRAMS, ROOT

    scenario = load_scenario(filename=DIAGRAMS / "pour.yaml")
    job = ep.RolloutJob(policy=str(ROOT / "policies" / "pour_novision.pt"), attention=None,
                        scenario=scenario, mug="brown", position=3, mug_xy_yaw=(0.6, -0.2, 90.0))

    def nan_rollout(*args, **kwargs):
        raise RuntimeError("SceneGraph encountered a non-finite value on a pose input port")

    monkeypatch.setattr(ep, "rollout", nan_rollout)
    row = ep.run_rollout_job(job)
    assert row["diverged"] and not row["success"] and row["position"] == 3
    assert row["in_mug"] is None and row["mug_xy_yaw"] == [0.6, -0.2, 90.0]

    def other_error(*args, **kwargs):
        raise RuntimeError("something else broke")

    monkeypatch.setattr(ep, "rollout", other_error)
    with pytest.raises(RuntimeError, match="something else"):
        ep.run_rollout_job(job)
