"""One variant of a study as a Dask task: run ``tsunami run`` in its own directory, resumably.

``run_variant(spec)`` runs on a Dask worker. It takes a lock on the variant's directory, skips
the run if the directory already holds a finished run of the same resolved scenario (SHA-256 of
the scenario as ``run.json`` records it), restarts from ``checkpoint.npz`` when the checkpoint
belongs to that scenario, and otherwise starts afresh. The run is one subprocess::

    python -m pipelines.study_task run SCENARIO --out DIR --quiet --threads N --set ...

which is ``python -m pipelines run ...`` behind a guard: on Linux it asks the kernel
(``prctl(PR_SET_PDEATHSIG, SIGINT)``) for a SIGINT when the worker that started it dies, so a
run whose worker was killed (out of memory, node lost) does not live on as an orphan beside the
retried task. SIGINT is what Ctrl-C sends: the run writes a checkpoint of its last whole step and
``run.json`` status ``interrupted``, then exits. The lock (``flock`` on ``DIR/.study.lock``, held
by the run process too) makes the retry wait for that exit before it resumes from the checkpoint.

A run process that dies of a signal, or is interrupted, raises ``VariantLost``, which Dask retries
(``retries=``) on any worker; a lost worker is re-scheduled by Dask itself (the scheduler's
``allowed-failures``). A run that ends by itself (completed, stopped, aborted as unstable, bad
input, an exception) returns: running it again would give the same answer.

This module imports nothing of the project beyond the CLI it starts, so a worker stays light.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

FINISHED = ("completed", "stopped (max steps)")
TASK_FILE = "study-task.json"
#: seconds a task waits for the run of a lost worker to let go of the variant's directory
ORPHAN_WAIT_S = 60.0


class VariantLost(RuntimeError):
    """The run process of a variant died (signal) or was interrupted: retry it elsewhere."""


def scenario_sha256(scenario: Any) -> str:
    """SHA-256 of a resolved scenario's canonical JSON (as ``pipelines.output``'s fingerprint)."""
    import hashlib

    text = json.dumps(scenario, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def read_json(path: Path) -> dict[str, Any]:
    """The JSON object in ``path``, or {} when it is missing or half-written."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _write_json(path: Path, data: dict[str, Any]) -> None:
    """Atomic write (temporary file + rename): a killed worker leaves the old or the new file."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    os.replace(tmp, path)


def finished(vdir: Path, sha256: str | None, max_steps: int | None = None) -> bool:
    """True if ``vdir`` holds a finished run of the scenario with hash ``sha256``.

    ``stopped (max steps)`` counts only for the same ``max_steps`` (``study-task.json``), a
    ``completed`` run whatever the step limit. ``sha256=None`` checks the status alone.
    """
    info = read_json(vdir / "run.json")
    status = info.get("status", "")
    if status not in FINISHED:
        return False
    if sha256 is None:
        return True
    if scenario_sha256(info.get("scenario")) != sha256:
        return False
    if status == "completed":
        return True
    return read_json(vdir / TASK_FILE).get("max_steps") == max_steps


def checkpoint_matches(path: Path, sha256: str | None) -> bool:
    """True if ``path`` is a checkpoint of the scenario with hash ``sha256`` (None: exists)."""
    if not path.is_file():
        return False
    if sha256 is None:
        return True
    try:
        import numpy as np

        with np.load(path) as data:
            meta = json.loads(bytes(data["__meta__"]).decode())
    except Exception:  # noqa: BLE001  (any unreadable file: start afresh)
        return False
    return scenario_sha256(meta.get("scenario")) == sha256


def run_arguments(spec: dict[str, Any], vdir: Path) -> list[str]:
    """The ``tsunami run`` arguments of a variant (with ``--restart`` when it can resume)."""
    args = ["run", spec["scenario"], "--out", str(vdir), "--quiet", "--threads",
            str(spec["threads"])]
    for s in spec["set"]:
        args += ["--set", s]
    if spec.get("t_end") is not None:
        args += ["--t-end", repr(spec["t_end"])]
    if spec.get("max_steps") is not None:
        args += ["--max-steps", str(spec["max_steps"])]
    started = bool(read_json(vdir / "run.json").get("status"))
    if started and checkpoint_matches(vdir / "checkpoint.npz", spec.get("sha256")):
        args += ["--restart", str(vdir / "checkpoint.npz")]
    return args


@contextlib.contextmanager
def _locked(vdir: Path):
    """An exclusive ``flock`` on ``vdir/.study.lock``, held by the run process too.

    Waits for a run of a lost worker that still holds it (it checkpoints and exits on the
    SIGINT of its parent's death); one that has not let go after ``ORPHAN_WAIT_S`` on this
    host is killed (its last periodic checkpoint stays).
    """
    import fcntl

    with open(vdir / ".study.lock", "a+") as lock:
        t0 = time.monotonic()
        killed = False
        while True:
            try:
                fcntl.flock(lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                pass
            if not killed and time.monotonic() - t0 > ORPHAN_WAIT_S:
                killed = True
                record = read_json(vdir / TASK_FILE)
                if record.get("host") == socket.gethostname() and record.get("run_pid"):
                    with contextlib.suppress(OSError):
                        os.kill(int(record["run_pid"]), signal.SIGKILL)
            time.sleep(0.1)
        yield lock


def run_variant(spec: dict[str, Any]) -> dict[str, Any]:
    """Run (or resume, or skip) one variant; the Dask task.

    Args:
        spec: ``name``, ``dir`` (absolute), ``scenario``, ``set`` (the variant's overrides),
            ``t_end``, ``max_steps``, ``threads``, ``sha256`` (of the resolved scenario).

    Returns:
        ``name``, ``status`` (run.json's), ``returncode``, ``wall_s``, ``attempt``,
        ``restarted``, ``skipped`` (already finished), ``worker_pid``.

    Raises:
        VariantLost: the run process died of a signal or was interrupted (Dask retries).
    """
    vdir = Path(spec["dir"])
    vdir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    result = {"name": spec["name"], "worker_pid": os.getpid(), "restarted": False,
              "skipped": False, "returncode": 0, "attempt": 0}
    with _locked(vdir) as lock:
        task = read_json(vdir / TASK_FILE)
        if finished(vdir, spec["sha256"], spec.get("max_steps")):
            result.update(status=read_json(vdir / "run.json")["status"], skipped=True,
                          wall_s=time.perf_counter() - t0, attempt=task.get("attempts", 0))
            return result
        args = run_arguments(spec, vdir)
        attempt = int(task.get("attempts", 0)) + 1 if task.get("sha256") == spec["sha256"] else 1
        result.update(attempt=attempt, restarted="--restart" in args)
        command = [sys.executable, "-m", "pipelines.study_task", str(os.getpid()), *args]
        record = {"name": spec["name"], "sha256": spec["sha256"],
                  "max_steps": spec.get("max_steps"), "attempts": attempt,
                  "worker_pid": os.getpid(), "host": socket.gethostname(), "started": time.time(),
                  "restarted": result["restarted"], "command": command}
        env = dict(os.environ)
        env["NUMBA_NUM_THREADS"] = str(spec["threads"])
        with open(vdir / "study.log", "a") as log:
            log.write(f"--- attempt {attempt} on {record['host']} (worker pid {os.getpid()}): "
                      f"{' '.join(args)}\n")
            log.flush()
            proc = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=env,
                                    pass_fds=(lock.fileno(),))
            record["run_pid"] = proc.pid
            _write_json(vdir / TASK_FILE, record)
            rc = proc.wait()
    status = read_json(vdir / "run.json").get("status", "")
    result.update(status=status or f"exit {rc}", returncode=rc, wall_s=time.perf_counter() - t0)
    # a signal (SIGKILL of the OOM killer, a lost node) or an interrupt may not come again; an
    # error of the run itself (unstable, bad input, an exception: exit 1 or 2) would
    if rc < 0 or rc == 130 or status == "interrupted":
        raise VariantLost(f"{spec['name']}: the run process ended with "
                          f"{'signal ' + str(-rc) if rc < 0 else 'exit ' + str(rc)}, status "
                          f"{status!r} (attempt {attempt}); see {vdir / 'study.log'}")
    return result


def _die_with_parent(parent_pid: int) -> bool:
    """Ask Linux for SIGINT when the worker that started this process dies (no-op elsewhere).

    Returns False if that worker is already gone (it died before the request: no signal will
    come, the run must not start).
    """
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        pr_set_pdeathsig = 1
        libc.prctl(pr_set_pdeathsig, int(signal.SIGINT), 0, 0, 0)
    except (OSError, AttributeError):
        return True
    return os.getppid() == parent_pid


def main(argv: list[str]) -> int:
    """``python -m pipelines.study_task PARENT_PID run ...``: the CLI run, tied to its worker."""
    # SIGINT must raise KeyboardInterrupt here even when this process inherited it ignored (a
    # study started with nohup or '&' from a script: Python then keeps SIG_IGN), or the SIGINT
    # of the worker's death would not stop the run (it would hold the lock until ORPHAN_WAIT_S)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        if not _die_with_parent(int(argv[0])):
            return 130
        from pipelines.cli import main as cli_main

        return cli_main(argv[1:])
    except KeyboardInterrupt:  # SIGINT before the CLI's own handler is in place
        return 130


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
