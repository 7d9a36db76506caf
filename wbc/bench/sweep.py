"""Bench section ``sweep``: how ``wbc sweep`` scales on Ray.

One sweep (``force-control`` x 8 partners, 4 with ``--quick``; a short carry:
``carry.duration`` 2 s, 3.5 s simulated, so a run is ~2-4 s of one core) run
three ways: an embedded local Ray with 1 worker, with 2 workers, and a
2-node Ray cluster on this machine's loopback address
(``ray.cluster_utils.Cluster``: a head and a worker node, 1 CPU each; what
``ray start --head`` + ``ray start --address`` on two machines make).  Prints
runs per minute (the whole sweep after Ray is up: the one shared teaching
included) and the ratio to 1 worker; Ray's start-up is printed apart.  A
sweep is embarrassingly parallel: the ideal ratio is the CPU count, less the
teaching that every run of the variant waits for.
"""

from __future__ import annotations

import logging
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any


def _sweep(n_partners: int, folder: Path):
    import yaml

    from wbc.config.sweep import load_sweep

    p = folder / "bench_sweep.yaml"
    p.write_text(yaml.safe_dump({
        "name": "bench", "experiments": ["force-control"], "partners": f"1-{n_partners}",
        "variants": {"carry.duration": [2.0], "duration": [3.5]}}))
    return load_sweep(p)


def _timed(sweep, folder: Path, **ray_args) -> dict[str, float]:
    from wbc.sweep.runner import ray_session, run_sweep

    t0 = time.perf_counter()
    with ray_session(**ray_args) as cpus:
        up = time.perf_counter() - t0
        t1 = time.perf_counter()
        out = run_sweep(sweep, folder, worst=0)
        wall = time.perf_counter() - t1
    runs = len(out.rows)
    return {"cpus": cpus, "runs": runs, "failed": len(out.failed), "startup_s": up,
            "wall_s": wall, "runs_per_min": 60.0 * runs / wall,
            "ray_nodes_used": len({r.get("ray_node") for r in out.rows})}


def _cluster(sweep, folder: Path) -> dict[str, float]:
    """The sweep on a 2-node Ray cluster on the loopback (1 CPU per node)."""
    from wbc.sweep.runner import _quiet_env

    _quiet_env()
    from ray.cluster_utils import Cluster

    tmp = tempfile.mkdtemp(prefix=f"wbc-ray-{os.getpid()}-")
    # the cluster notes its address in RAY_TMPDIR/ray (default /tmp/ray): keep it in tmp
    old_tmpdir = os.environ.get("RAY_TMPDIR")
    os.environ["RAY_TMPDIR"] = tmp
    (Path(tmp) / "ray").mkdir()
    t0 = time.perf_counter()
    node = dict(num_cpus=1, node_ip_address="127.0.0.1", temp_dir=tmp)
    cluster = Cluster(initialize_head=True, head_node_args=dict(node, include_dashboard=False))
    try:
        cluster.add_node(**node)
        cluster.wait_for_nodes()
        up = time.perf_counter() - t0
        res = _timed(sweep, folder, address=cluster.address)
        res["startup_s"] += up
        return res
    finally:
        import ray

        if ray.is_initialized():
            ray.shutdown()
        cluster.shutdown()
        if old_tmpdir is None:
            os.environ.pop("RAY_TMPDIR", None)
        else:
            os.environ["RAY_TMPDIR"] = old_tmpdir
        shutil.rmtree(tmp, ignore_errors=True)


def run(quick: bool = False) -> dict[str, Any]:
    logging.getLogger("ray").setLevel(logging.ERROR)
    n = 4 if quick else 8
    results: dict[str, Any] = {"partners": n}
    with tempfile.TemporaryDirectory(prefix="wbc-bench-sweep-") as tmp:
        base = Path(tmp)
        sweep = _sweep(n, base)
        for name, kw in (("local_1_worker", {"workers": 1}), ("local_2_workers", {"workers": 2})):
            print(f"  sweep bench: {name} ...", file=sys.stderr)
            results[name] = _timed(sweep, base / name, **kw)
        print("  sweep bench: 2-node cluster on 127.0.0.1 ...", file=sys.stderr)
        results["cluster_2_nodes"] = _cluster(sweep, base / "cluster")
    one = results["local_1_worker"]["runs_per_min"]
    for k in ("local_2_workers", "cluster_2_nodes"):
        results[k]["ratio_to_1_worker"] = results[k]["runs_per_min"] / one
    print(f"wbc sweep on Ray: force-control x {n} partners (short carries), runs per minute")
    print(f"  {'':28s} {'CPUs':>5s} {'nodes':>6s} {'Ray up (s)':>11s} {'sweep (s)':>10s} "
          f"{'runs/min':>9s} {'x 1 worker':>11s}")
    for k, label in (("local_1_worker", "embedded, 1 worker"),
                     ("local_2_workers", "embedded, 2 workers"),
                     ("cluster_2_nodes", "2-node cluster, loopback")):
        r = results[k]
        print(f"  {label:28s} {r['cpus']:5g} {r['ray_nodes_used']:6d} {r['startup_s']:11.1f} "
              f"{r['wall_s']:10.1f} "
              f"{r['runs_per_min']:9.2f} {r.get('ratio_to_1_worker', 1.0):11.2f}")
    return results
