"""The Ray backend on a cluster of two nodes (ray.cluster_utils.Cluster on
this machine): the package travels to the workers with the runtime_env
(executor.shipped_runtime_env), two pour rollouts are pinned by a custom
resource to the second node, and their rows are those of the rollouts run
in this process."""

from __future__ import annotations

import sys

import pytest

from conftest import ROOT, ray_or_skip

#: One pytest-xdist worker runs every Ray test: two local Ray clusters at once
#: would contend for the same ports and cores.
pytestmark = pytest.mark.xdist_group("ray")

#: A resource only the second node has: the rollouts must run there.
PIN = "objattn_second_node"
#: What a row records about the machine it ran on, not about the rollout.
TIMING = ("wall_s", "realtime_factor")


def located_rollout(job):
    """(row, the node it ran on, where its drake_objattn was imported from)."""
    import ray

    import drake_objattn
    from drake_objattn.tasks.rollout import run_rollout_job

    return (run_rollout_job(job), ray.get_runtime_context().get_node_id(),
            drake_objattn.__file__)


def rollout_jobs():
    from drake_objattn.resources import scenario_path
    from drake_objattn.scenario import load_scenario
    from drake_objattn.tasks.rollout import RolloutJob
    from drake_objattn.tasks.pour.conditions import condition_scenario, heldout_positions

    scenario = load_scenario(filename=scenario_path("pour"))
    # Paths relative to the project root: a worker finds them in its shipped copy.
    return [RolloutJob(policy="policies/pour.pt", attention="attention/pour_brown.pt",
                       scenario=condition_scenario(scenario, spot, mug_variant="brown"),
                       mug="brown", position=k, mug_xy_yaw=tuple(spot))
            for k, spot in enumerate(heldout_positions(scenario, 2))]


def test_rollouts_on_a_second_node_give_the_in_process_rows(monkeypatch):
    ray_or_skip()
    import ray
    from ray import cloudpickle
    from ray.cluster_utils import Cluster

    from drake_objattn import executor

    monkeypatch.chdir(ROOT)
    jobs = rollout_jobs()
    from drake_objattn.tasks.rollout import run_rollout_job

    here = executor.map_jobs(run_rollout_job, jobs, executor="inprocess")
    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # tests/ is not shipped
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    try:
        second = cluster.add_node(num_cpus=1, resources={PIN: 2})
        cluster.wait_for_nodes()
        executor.configure("ray", cluster.address, resources={PIN: 1})
        there = executor.map_jobs(located_rollout, jobs, workers=2)
    finally:
        executor.configure("auto")
        ray.shutdown()
        cluster.shutdown()
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert {node for _, node, _ in there} == {second.node_id}
    # The workers imported the shipped copy of the package, not this checkout.
    assert all(not module.startswith(str(ROOT)) for _, _, module in there), there[0][2]
    strip = [{k: v for k, v in row.items() if k not in TIMING} for row in here]
    assert [{k: v for k, v in row.items() if k not in TIMING} for row, _, _ in there] == strip
    assert all(row["success"] for row in strip)  # two real pours, not two empty rows

