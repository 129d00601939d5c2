"""The identification jobs' progress channel."""


def test_the_progress_manager_exits_when_its_web_process_is_gone(tmp_path):
    """Killed backends left their progress manager (and so its fork server) behind, 190 MB each."""
    import os
    import subprocess
    import sys
    import time

    script = tmp_path / "parent.py"
    script.write_text(
        "import os\n"
        "from backend.identification import jobs\n"
        "if __name__ == '__main__':\n"
        "    jobs.progress_queue().put(1)\n"
        "    print(jobs._manager._process.pid, flush=True)\n"
        "    os._exit(0)  # no shutdown at all, as if killed\n"
    )
    env = dict(os.environ, PYTHONPATH=os.getcwd())
    out_path = tmp_path / "out.txt"
    with open(out_path, "w") as out:  # a file, not a pipe: an orphan must not hold up the test
        done = subprocess.run([sys.executable, str(script)], stdout=out, stderr=subprocess.STDOUT, timeout=60, env=env)
    assert done.returncode == 0, out_path.read_text()
    manager = int(out_path.read_text().strip().splitlines()[-1])
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        try:
            os.kill(manager, 0)
        except ProcessLookupError:
            return
        time.sleep(0.1)
    raise AssertionError(f"orphaned progress manager {manager} still alive")
