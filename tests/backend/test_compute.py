"""The compute pool runs jobs in other processes and hands back results and errors."""

from __future__ import annotations

import asyncio
import os

import pytest

from backend.compute import ComputePool, ComputeUnavailable


def _pid_and_square(x: float) -> tuple[int, float]:
    return os.getpid(), x * x


def _fails(message: str) -> None:
    raise ValueError(message)


def _dies() -> None:
    os._exit(3)


@pytest.fixture(scope="module")
def pool():
    p = ComputePool(workers=1)
    p.start()
    yield p
    p.close()


def test_result_comes_from_another_process(pool):
    pid, y = asyncio.run(pool.run(_pid_and_square, 3.0))
    assert y == 9.0 and pid != os.getpid()


def test_job_errors_are_reraised_unchanged(pool):
    with pytest.raises(ValueError, match="bad gains"):
        asyncio.run(pool.run(_fails, "bad gains"))


def test_a_dead_worker_is_reported_and_the_pool_recovers(pool):
    with pytest.raises(ComputeUnavailable):
        asyncio.run(pool.run(_dies))
    assert asyncio.run(pool.run(_pid_and_square, 2.0))[1] == 4.0


def test_closed_pool_restarts_on_demand():
    p = ComputePool(workers=1)
    p.close()
    assert asyncio.run(p.run(_pid_and_square, 1.5))[1] == 2.25
    p.close()
    with pytest.raises(ValueError):
        ComputePool(workers=0)
