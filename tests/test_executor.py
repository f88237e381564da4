"""executor.map_jobs: in order, the same results in-process and in workers."""

import os

import pytest

from drake_objattn.executor import map_jobs


def square_and_pid(x):
    return x * x, os.getpid()


def test_map_jobs_in_process_and_in_workers_agree():
    done = []
    local = map_jobs(square_and_pid, range(5), workers=1, on_done=done.append)
    spawned = map_jobs(square_and_pid, range(5), workers=2)
    assert [v for v, _ in local] == [v for v, _ in spawned] == [0, 1, 4, 9, 16]
    assert {pid for _, pid in local} == {os.getpid()}
    assert os.getpid() not in {pid for _, pid in spawned}
    assert len(done) == 5


def test_map_jobs_rejects_bad_worker_counts():
    with pytest.raises(ValueError, match="workers=0"):
        map_jobs(square_and_pid, [1], workers=0)
