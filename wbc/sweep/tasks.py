"""The work of a sweep, one function per Ray task (run in Ray's worker processes).

Each is a plain function of plain data (a scenario as a mapping, seeds,
names), so that a sweep's row is the very computation of ``wbc experiment``:
:func:`teach` is :func:`wbc.transport.experiments.learn_from_teaching` in the
variant's scenario (once per variant, shared by its experiments and partners,
as one ``wbc experiment`` shares it between its partners), :func:`carry_one`
is :func:`wbc.transport.experiments.partner_run`, and :func:`worst_run` is
:func:`wbc.transport.experiments.run_experiment` itself, for the figures of the
worst runs.
"""

from __future__ import annotations

import hashlib
import os
import socket
import tempfile
import time
from pathlib import Path
from typing import Any

from wbc.world.scenario import REPO_ROOT


def local_scenario(data: dict, driver_root: str):
    """The scenario ``data`` (a ``Scenario.model_dump``) on this machine: a
    robot file under the driver's repository (``driver_root``) is looked up
    under this one's, so a cluster's nodes may keep the repository elsewhere."""
    from wbc.world.scenario import scenario_from_dict

    data = dict(data, robot=dict(data["robot"]))
    desc = Path(data["robot"]["description"])
    if desc.is_absolute() and not desc.is_file():
        try:
            data["robot"]["description"] = str(REPO_ROOT / desc.relative_to(driver_root))
        except ValueError:
            pass
    return scenario_from_dict(data, source=REPO_ROOT / "scenarios" / "sweep.yaml")


def teach(data: dict, driver_root: str):
    """Teach four demonstrations in the scenario and learn the Carry stage."""
    from wbc.transport.experiments import learn_from_teaching

    stage, _ = learn_from_teaching(local_scenario(data, driver_root))
    return stage


#: what a worker's results depend on besides the data it is sent: the package's
#: Python and C++ sources, the stacks and the robot descriptions (globs under the root)
CODE_FILES = ("wbc/**/*.py", "wbc/native/src/*", "tasks/*.yaml", "robots/*.yaml")


_CODE: dict[str, str] = {}


def code_id() -> dict[str, str]:
    """The code this process runs: ``root``, the folder its ``wbc`` was
    imported from, and ``sha``, a SHA-1 of :data:`CODE_FILES` there (their
    paths and bytes, in order).  The driver compares it with its own: a worker
    that imported another ``wbc`` (Ray puts the driver's working directory first
    on its workers' ``sys.path``; a cluster node with another checkout) would
    give rows of other code."""
    if _CODE:                                   # once per process
        return _CODE
    import wbc

    root = Path(wbc.__file__).resolve().parents[1]
    h = hashlib.sha1()
    for pattern in CODE_FILES:
        for f in sorted(root.glob(pattern)):
            if f.is_file():
                h.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes())
    _CODE.update(root=str(root), sha=h.hexdigest())
    return _CODE


def carry_one(experiment: str, data: dict, driver_root: str, stage, seed: int,
              perception: bool) -> dict[str, Any]:
    """One run: experiment ``experiment``'s carry with partner ``seed``; its
    metrics, wall time (s), node and :func:`code_id`."""
    from wbc.transport.experiments import partner_run

    t0 = time.perf_counter()
    _, m = partner_run(experiment, local_scenario(data, driver_root), stage, seed, perception)
    return {"metrics": m, "seconds": time.perf_counter() - t0,
            "node": f"{socket.gethostname()}:{os.getpid()}", "ray_node": _ray_node(),
            "code": code_id()}


def _ray_node() -> str:
    """The Ray node this task runs on (the first 12 hex digits of its id), or ""."""
    try:
        import ray

        return ray.get_runtime_context().get_node_id()[:12]
    except Exception:                      # not in a Ray worker (called directly)
        return ""


def worst_run(experiment: str, data: dict, driver_root: str, seed: int, perception: bool
              ) -> dict[str, bytes]:
    """``wbc experiment EXPERIMENT --scenario VARIANT --seed SEED`` in a
    temporary folder: its metrics.json and figures, as bytes by file name (the
    driver writes them; a cluster node's disk is not the driver's)."""
    import yaml

    from wbc.transport.experiments import run_experiment

    sc = local_scenario(data, driver_root)
    dump = sc.model_dump(mode="json")
    dump["robot"]["description"] = str(sc.robot_path())
    with tempfile.TemporaryDirectory(prefix="wbc-worst-") as tmp:
        path = Path(tmp) / "scenario.yaml"
        path.write_text(yaml.safe_dump(dump, sort_keys=False), encoding="utf-8")
        out = Path(tmp) / "out"
        run_experiment(experiment, out, seed=seed, scenario=path, perception=perception)
        return {p.name: p.read_bytes() for p in sorted(out.iterdir())
                if p.suffix in (".json", ".png")}
