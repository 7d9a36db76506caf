"""``wbc sweep``: experiments x partners x scenario variants, in parallel on Ray.

:func:`run_sweep` runs every run of a :class:`wbc.config.sweep.Sweep` that its
results folder does not hold yet, as Ray tasks: one teaching per variant
(:func:`wbc.sweep.tasks.teach`, its learned stage shared through Ray's object
store by every carry of that variant), one task per carry
(:func:`wbc.sweep.tasks.carry_one`).  Rows stream to ``runs.jsonl`` as runs
finish (:mod:`wbc.sweep.results`); a killed sweep keeps every finished run and
``resume`` runs only what is missing.  Then the worst runs of each experiment
are re-run as ``wbc experiment`` (:func:`wbc.sweep.tasks.worst_run`) for their
figures, and the report page is written (:mod:`wbc.sweep.report`).

Ray (:func:`ray_session`): by default an embedded local Ray on every core (or
``workers``), on the loopback address only, no dashboard, its logs and
sockets in a temporary folder removed at the end; with ``address``, the
driver joins an existing cluster (``ray start --head`` on one machine,
``ray start --address HEAD:6379`` on the others; docs/sweep.md).
"""

from __future__ import annotations

import collections
import contextlib
import json
import logging
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from wbc.config.sweep import Sweep
from wbc.errors import WbcError
from wbc.sweep import results as R
from wbc.world.scenario import REPO_ROOT

#: metrics that decide which runs are the worst (largest first), per experiment
WORST_BY = "force_err_max_N"


@dataclass
class SweepOutcome:
    """What a sweep did: rows in the folder, runs done now, failures, time."""

    folder: Path
    rows: list[dict]
    ran: int
    skipped: int
    failed: list[dict] = field(default_factory=list)
    seconds: float = 0.0
    cpus: float = 0.0
    worst: list[Path] = field(default_factory=list)
    mismatches: list[str] = field(default_factory=list)


def _quiet_env(loopback: bool = True) -> None:
    """Ray's environment, before it is imported: no usage statistics (no
    network); with ``loopback`` (an embedded Ray, a cluster on 127.0.0.1),
    node addresses stay on the loopback."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    os.environ.setdefault("RAY_DEDUP_LOGS", "0")
    if loopback:
        # ray resolves 127.0.0.1 to the machine's routable address unless it takes
        # this machine for a single-node one (the flag it uses on macOS / Windows)
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")


def _is_loopback(address: str) -> bool:
    host = address.rpartition(":")[0].strip("[]") or address
    return host in ("localhost", "::1") or host.startswith("127.")


@contextlib.contextmanager
def ray_session(address: str | None = None, workers: int | None = None) -> Iterator[float]:
    """Ray for the block: an embedded local one (``workers`` CPUs, default
    every core) or the cluster at ``address``; yields the CPUs it has."""
    _quiet_env(loopback=not address or _is_loopback(address))
    import ray

    if ray.is_initialized():                 # e.g. a caller's own Ray (tests, benchmarks)
        yield float(ray.cluster_resources().get("CPU", 1.0))
        return
    tmp = None
    kw: dict = dict(include_dashboard=False, logging_level=logging.ERROR, log_to_driver=False,
                    configure_logging=True)
    on_term = signal.getsignal(signal.SIGTERM)
    try:
        if address:
            _probe(address)
            try:
                ray.init(address=address, **kw)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise WbcError(f"--address {address}: cannot join a Ray cluster there "
                               f"({str(exc).splitlines()[0] if str(exc) else exc}); start one "
                               "with `ray start --head` (docs/sweep.md)") from None
        else:
            n = workers or os.cpu_count() or 1
            _remove_stale_temp()
            tmp = tempfile.mkdtemp(prefix=f"wbc-ray-{os.getpid()}-")
            ray.init(num_cpus=n, _temp_dir=tmp, _node_ip_address="127.0.0.1",
                     object_store_memory=200 * 1024 * 1024, **kw)
        if callable(on_term) and threading.current_thread() is threading.main_thread():
            # ray.init puts its own fatal-signal handler on SIGTERM: keep ours (the
            # command line's: stop as Ctrl-C does, keeping every finished row)
            signal.signal(signal.SIGTERM, on_term)
        yield float(ray.cluster_resources().get("CPU", 1.0))
    finally:
        if ray.is_initialized():
            ray.shutdown()
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def _remove_stale_temp() -> None:
    """Remove the temporary folders of embedded Rays whose driver died without
    cleaning up (killed): ``wbc-ray-<pid>-*`` of a pid no longer running."""
    for d in Path(tempfile.gettempdir()).glob("wbc-ray-*-*"):
        pid = d.name.split("-")[2]
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            shutil.rmtree(d, ignore_errors=True)
        except PermissionError:                 # another user's live process
            pass


def _probe(address: str, timeout: float = 5.0) -> None:
    """Fail at once, not after Ray's minutes of retries, when nothing listens
    at ``address`` (``HOST:PORT``; other forms are left to Ray)."""
    import socket

    host, _, port = address.rpartition(":")
    if not host or not port.isdigit() or "/" in host:
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as exc:
        raise WbcError(f"--address {address}: no Ray cluster answers there ({exc.strerror or exc}"
                       "); start one with `ray start --head` (docs/sweep.md)") from None


def _error_text(exc: BaseException) -> str:
    cause = getattr(exc, "cause", None) or exc
    text = str(cause).strip().splitlines()
    return f"{type(cause).__name__}: {text[-1] if text else ''}"


def run_sweep(sweep: Sweep, folder: str | Path, *, resume: bool = False,
              address: str | None = None, workers: int | None = None, worst: int = 3,
              on_row: Callable[[dict, int, int], None] | None = None) -> SweepOutcome:
    """Run ``sweep`` into ``folder`` (see the module docstring); the folder's
    lock and its refusal of another run's results are the caller's
    (:func:`wbc.outdir.open_results`).  ``worst``: how many of each
    experiment's worst runs get their figures (0: none).  ``on_row(row, done,
    total)`` is called as each row is written.  A Ctrl-C stops it with every
    finished row kept (:class:`wbc.transport.experiments.RunInterrupted`)."""
    from wbc.transport.experiments import RunInterrupted

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if resume:
        R.check_resume(folder, sweep)
    rows = R.read_rows(folder) if resume else []
    done = R.done_keys(sweep, rows)
    todo = [r for r in sweep.runs() if R.run_key(*r) not in done]
    total = len(sweep.runs())
    t0 = time.perf_counter()
    out = SweepOutcome(folder, rows, 0, total - len(todo))
    writer = None
    try:
        with ray_session(address, workers) as cpus:   # Ray first: no results if it fails
            out.cpus = cpus
            R.write_spec(folder, sweep)
            writer = R.RowWriter(folder)
            if todo:
                _run_all(sweep, todo, writer, out, on_row, total, cpus)
            out.rows = R.read_rows(folder)
            if worst > 0:
                _worst_runs(sweep, folder, out, worst)
    except KeyboardInterrupt:
        raise RunInterrupted(
            f"{len(done) + out.ran} of {total} run(s) finished, kept in {folder / R.ROWS}; "
            "`wbc sweep ... --resume` runs the rest") from None
    finally:
        if writer is not None:
            writer.close()
        out.seconds = time.perf_counter() - t0
    out.rows = R.read_rows(folder)
    out.failed = [r for r in out.rows if "error" in r]
    return out


def _run_all(sweep: Sweep, todo: list[tuple[str, int, int]], writer: R.RowWriter,
             out: SweepOutcome, on_row, total: int, cpus: float) -> None:
    import ray

    from wbc.sweep import tasks

    teach = ray.remote(num_cpus=1, max_retries=1)(tasks.teach)
    carry = ray.remote(num_cpus=1, max_retries=1)(tasks.carry_one)
    root = str(REPO_ROOT)
    mine = tasks.code_id()
    # before any run: a worker of another wbc gives its rows for ours
    _same_code(ray.get(ray.remote(num_cpus=1)(tasks.code_id).remote()), mine, "a Ray worker")
    stages: dict[int, object] = {}               # variant -> its learned stage (a ref)
    scenarios: dict[int, object] = {}            # variant -> its scenario (in the store)
    pending: dict = {}
    queue = collections.deque(todo)
    window = max(4, int(2 * cpus) + 2)           # submitted ahead of the free CPUs
    done = total - len(todo)
    try:
        while queue or pending:
            while queue and len(pending) < window:
                exp, vi, seed = queue.popleft()
                if vi not in stages:
                    scenarios[vi] = ray.put(sweep.variants[vi].scenario)
                    stages[vi] = teach.remote(scenarios[vi], root)
                ref = carry.remote(exp, scenarios[vi], root, stages[vi], seed,
                                   sweep.config.perception)
                pending[ref] = (exp, vi, seed)
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                exp, vi, seed = pending.pop(ref)
                values = sweep.variants[vi].values
                try:
                    res = ray.get(ref)
                except Exception as exc:           # the run raised: its row says why
                    res = {"error": exc}
                if "error" in res:
                    row = R.metric_row(exp, vi, values, seed, error=_error_text(res["error"]))
                else:
                    _same_code(res["code"], mine, f"the worker {res['node']}")
                    row = R.metric_row(exp, vi, values, seed, res["metrics"],
                                       seconds=res["seconds"], node=res["node"],
                                       ray_node=res["ray_node"])
                writer.write(row)
                out.ran += 1
                done += 1
                if on_row is not None:
                    on_row(row, done, total)
    finally:
        for ref in pending:                        # interrupted: stop what still runs
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)


def _same_code(theirs: dict[str, str], mine: dict[str, str], who: str) -> None:
    """Refuse (:class:`WbcError`) a worker whose :func:`wbc.sweep.tasks.code_id`
    is not the driver's: its rows would be another code's figures."""
    if theirs["sha"] == mine["sha"]:
        return
    raise WbcError(
        f"{who} runs wbc from {theirs['root']} (code {theirs['sha'][:10]}), not this "
        f"driver's {mine['root']} (code {mine['sha'][:10]}); no run of another code is kept. "
        "Ray puts the folder `wbc sweep` is started in first on its workers' path: start it "
        "from the checkout it should run (or from outside any), and on a cluster give every "
        "node the same checkout (docs/sweep.md)")


def _worst_runs(sweep: Sweep, folder: Path, out: SweepOutcome, n: int) -> None:
    """Re-run each experiment's ``n`` worst runs (by :data:`WORST_BY`) as
    ``wbc experiment`` into ``folder/worst/<experiment>-v<i>-p<seed>/`` for their
    figures; a re-run whose metrics differ from its row is a determinism
    failure (``out.mismatches``)."""
    import ray

    from wbc.outdir import write_text
    from wbc.sweep import tasks

    picks = []
    for exp in sweep.config.experiments:
        rows = [r for r in out.rows if r["experiment"] == exp and "error" not in r]
        rows.sort(key=lambda r: -_num(r.get(WORST_BY)))
        picks += rows[:n]
    wdir = folder / "worst"
    todo = [r for r in picks if not (wdir / _worst_name(r) / "metrics.json").is_file()]
    if not todo:
        out.worst = [wdir / _worst_name(r) for r in picks]
        return
    task = ray.remote(num_cpus=1, max_retries=1)(tasks.worst_run)
    refs = {task.remote(r["experiment"], sweep.variants[r["variant"]].scenario,
                        str(REPO_ROOT), r["partner"], sweep.config.perception): r for r in todo}
    print(f"wbc sweep: re-running the {len(todo)} worst run(s) for their figures",
          file=sys.stderr)
    for ref, r in refs.items():
        try:
            files = ray.get(ref)
        except Exception as exc:
            out.mismatches.append(f"{r['key']}: its re-run failed: {_error_text(exc)}")
            continue
        d = wdir / _worst_name(r)
        d.mkdir(parents=True, exist_ok=True)
        for name, data in files.items():
            if name == "metrics.json":
                m = json.loads(data)
                m["figures"] = [Path(f).name for f in m.get("figures", [])]
                m["sweep_row"] = r["key"]
                got = m["per_partner"][f"partner_{r['partner']}"]
                bad = [k for k, v in got.items() if not _same(v, r.get(k))]
                if bad:
                    out.mismatches.append(f"{r['key']}: its re-run differs in {bad}")
                write_text(d / name, json.dumps(m, indent=2))
            else:
                (d / name).write_bytes(data)
    out.worst = [wdir / _worst_name(r) for r in picks]


def _worst_name(row: dict) -> str:
    return f"{row['experiment']}-v{row['variant']}-p{row['partner']}"


def _num(v) -> float:
    return float(v) if isinstance(v, (int, float)) and v == v else float("-inf")


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and a != a and b != b:
        return True
    return a == b
