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


def test_call_blocks_a_worker_thread_for_the_same_result_and_errors(pool):
    """The session manager's form (it runs in a thread): the knee design goes through it."""
    pid, y = pool.call(_pid_and_square, 4.0)
    assert y == 16.0 and pid != os.getpid()
    with pytest.raises(ValueError, match="infeasible band"):
        pool.call(_fails, "infeasible band")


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


def test_close_ends_the_worker_processes():
    p = ComputePool(workers=1)
    pid, _ = asyncio.run(p.run(_pid_and_square, 1.0))
    p.close()
    deadline = __import__("time").monotonic() + 5.0
    while __import__("time").monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        __import__("time").sleep(0.05)
    raise AssertionError(f"compute worker {pid} still alive after close()")


def test_a_worker_whose_web_process_is_gone_exits_by_itself(tmp_path):
    """The worker's parent is the fork server: it must notice its web process died."""
    import subprocess
    import sys
    import time

    script = tmp_path / "parent.py"
    script.write_text(
        "import asyncio, os\n"
        "from backend.compute import ComputePool\n"
        "from tests.backend.test_compute import _pid_and_square\n"
        "if __name__ == '__main__':\n"
        "    pool = ComputePool(workers=1)\n"
        "    print(asyncio.run(pool.run(_pid_and_square, 2.0))[0], flush=True)\n"
        "    os._exit(0)  # no shutdown at all, as if killed\n"
    )
    env = dict(os.environ, PYTHONPATH=os.getcwd())
    out_path = tmp_path / "out.txt"
    with open(out_path, "w") as out:  # a file, not a pipe: the orphans must not hold up the test
        done = subprocess.run([sys.executable, str(script)], stdout=out, stderr=subprocess.STDOUT, timeout=60, env=env)
    assert done.returncode == 0, out_path.read_text()
    worker = int(out_path.read_text().strip().splitlines()[-1])
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        try:
            os.kill(worker, 0)
        except ProcessLookupError:
            return
        time.sleep(0.1)
    raise AssertionError(f"orphaned compute worker {worker} still alive")


def _sleeps(seconds: float) -> float:
    import time

    time.sleep(seconds)
    return seconds


def test_call_gives_up_after_its_timeout_and_the_pool_goes_on(pool):
    with pytest.raises(ComputeUnavailable, match="busy"):
        pool.call(_sleeps, 1.0, timeout_s=0.1)
    assert pool.call(_pid_and_square, 2.0)[1] == 4.0  # queued behind the sleeper, then served
