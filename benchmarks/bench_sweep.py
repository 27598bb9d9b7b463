"""Benchmark of ``madl sweep`` (issue 14): the distributed path against a serial loop, 1 and 2 workers.

A fixed rigid sweep of paper case 1 (the touch MADL, bisection, at N values
of tf from 1.9 to 2.2 s; default N = 12), in one run:

1. **serial loop**: :func:`madl.sweeps.jobs.run_job` on every point in this
   process, one after the other — no store, no folders, no Dask;
2. **1 worker**: :func:`madl.sweeps.run_sweep` on a LocalCluster of one worker
   process (store, point folders, CSV; no figures);
3. **2 workers**: the same on two worker processes.

Each cluster is started and warmed up (each worker solves one extra point,
not timed, so that imports and the compile cache are loaded) before its
sweep is timed; the start-up time is printed apart. The serial loop is
warmed the same way, and runs with ``MADL_THREADS=1`` like the workers. Reported: the wall times, the speed-up
t(1 worker)/t(2 workers) (target >= 1.7 on 2 cores) and the per-point
overhead of the distributed path, t(1 worker)/t(serial) - 1 (target <= 10 %).
Results are printed as a table and written as JSON.

Usage::

    python benchmarks/bench_sweep.py                       # ~2 min on 2 cores
    python benchmarks/bench_sweep.py --points 20 --json-out bench_sweep.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

# one thread per evaluation, as on the local cluster's workers (madl.sweeps.engine): the serial loop then does
# the same work per point as a worker, and the comparison measures the distributed path alone
os.environ.setdefault("MADL_THREADS", "1")


def _plan(n: int):
    from madl.config.schema import LinkModel
    from madl.payload.result import Criterion
    from madl.sweeps import Case, Vary, plan_sweep

    values = tuple(float(v) for v in np.round(np.linspace(1.9, 2.2, n), 6))
    return plan_sweep("paper-case1", [Vary("task.tf", values)], [Case(LinkModel.RIGID, Criterion.TOUCH)])


def _warm_tasks(k: int):
    from madl.config.schema import LinkModel
    from madl.payload.result import Criterion
    from madl.sweeps import Case, Vary, plan_sweep

    _, tasks = plan_sweep("paper-case1", [Vary("task.tf", tuple(1.85 - 0.01 * i for i in range(k)))],
                          [Case(LinkModel.RIGID, Criterion.TOUCH)])
    return tasks


def _distributed(definition, tasks, workers: int, root: Path) -> dict:
    from madl.sweeps import dask_engine, run_job, run_sweep
    from madl.sweeps.jobs import Job

    t0 = time.perf_counter()
    engine = dask_engine(workers=workers)
    # one untimed point per worker, all at once, so that each worker has imported madl and loaded the cache
    warm = [engine.submit(run_job, Job(t)) for t in _warm_tasks(workers)]
    for _ in engine.results(warm):
        pass
    start_s = time.perf_counter() - t0
    out = root / f"workers-{workers}"
    t1 = time.perf_counter()
    try:
        result = run_sweep(definition, tasks, out, engine_factory=lambda: engine, figures=False)
    finally:
        pass  # run_sweep closes the engine
    wall = time.perf_counter() - t1
    return {"workers": workers, "wall_s": wall, "startup_s": start_s, "points": len(result.rows),
            "done": sum(r.success for r in result.rows), "madl_kg": [r.madl_kg for r in result.rows],
            "sum_point_time_s": float(sum(r.time_s or 0.0 for r in result.rows))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--points", type=int, default=12, help="points of the sweep (tf from 1.9 to 2.2 s)")
    parser.add_argument("--json-out", type=Path, default=Path("bench_sweep.json"), help="where to write the JSON")
    args = parser.parse_args()

    from madl.sweeps import run_job
    from madl.sweeps.jobs import Job

    definition, tasks = _plan(args.points)
    run_job(Job(_warm_tasks(1)[0]))  # warm this process like the workers
    t0 = time.perf_counter()
    serial = [run_job(Job(t)) for t in tasks]
    serial_s = time.perf_counter() - t0
    root = Path(tempfile.mkdtemp(prefix="bench_sweep."))
    try:
        # the same runner with the serial engine: the same store, folders and bookkeeping per point, so the
        # comparison with one Dask worker measures the distributed path alone
        from madl.sweeps import run_sweep
        from madl.sweeps.engine import SerialEngine

        t1 = time.perf_counter()
        run_sweep(definition, tasks, root / "serial-engine", engine_factory=SerialEngine, figures=False)
        serial_engine_s = time.perf_counter() - t1
        one = _distributed(definition, tasks, 1, root)
        two = _distributed(definition, tasks, 2, root)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    same = ([o.summary.get("payload_max_kg") for o in serial] == one["madl_kg"] == two["madl_kg"])
    speedup = one["wall_s"] / two["wall_s"]
    overhead = one["wall_s"] / serial_engine_s - 1.0
    bare = one["wall_s"] / serial_s - 1.0
    report = {"points": len(tasks), "cores": os.cpu_count(), "machine": platform.node(), "serial_s": serial_s, "serial_engine_s": serial_engine_s,
              "overhead_1_worker_vs_bare_loop": bare,
              "one_worker": one, "two_workers": two, "speedup_2_over_1": speedup, "overhead_1_worker": overhead,
              "same_numbers": same, "targets": {"speedup_2_over_1": ">= 1.7", "overhead_1_worker": "<= 0.10"}}
    print(f"rigid case-1 touch sweep, {len(tasks)} points (tf 1.9..2.2 s), {os.cpu_count()} cores")
    print(f"{'path':<22}{'wall [s]':>10}{'per point [s]':>15}{'start-up [s]':>14}")
    print(f"{'bare loop (run_job)':<22}{serial_s:>10.2f}{serial_s / len(tasks):>15.3f}{'—':>14}")
    print(f"{'serial engine':<22}{serial_engine_s:>10.2f}{serial_engine_s / len(tasks):>15.3f}{'—':>14}")
    for r in (one, two):
        print(f"{'Dask, %d worker(s)' % r['workers']:<22}{r['wall_s']:>10.2f}{r['wall_s'] / len(tasks):>15.3f}"
              f"{r['startup_s']:>14.2f}")
    print(f"speed-up 2 workers / 1 worker: {speedup:.2f} (target >= 1.7)")
    print(f"overhead of the distributed path (1 worker vs the serial engine): {100 * overhead:+.1f} % (target <= 10 %)")
    print(f"(1 worker vs the bare loop without store or folders: {100 * bare:+.1f} %)")
    print(f"same MADLs on every path: {same}")
    args.json_out.write_text(json.dumps(report, indent=2, default=str) + "\n", encoding="utf-8")
    print(f"written {args.json_out}")


if __name__ == "__main__":
    main()
