"""``kctrack batch``: every trial of a session tree, in parallel on Dask (``kctrack[batch]``)."""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register ``batch``."""
    p = sub.add_parser("batch", help="every trial under a session folder, in parallel on Dask")
    p.add_argument("root", help="session folder (session / participant / trial)")
    p.add_argument("--out", required=True, help="output folder: OUT/<trial path>/, summary.csv")
    p.add_argument("--scheduler", help="address of a running Dask scheduler (default: local)")
    p.add_argument("--workers", type=int, help="local workers (default: one per core)")
    p.add_argument("--static-name", help="the static trials' folder name (default: says static)")
    p.add_argument("--force", action="store_true", help="redo trials whose outputs are current")
    p.set_defaults(func=run)


def _has_bokeh() -> bool:
    """Dask serves its dashboard only with bokeh installed."""
    import importlib.util

    return importlib.util.find_spec("bokeh") is not None


def _shut_down(client: object, cluster: object | None) -> None:
    """Close the client, then the local cluster, without Dask's shutdown chatter.

    A worker's connection closing while the cluster stops is how it stops,
    not an error: Dask's loggers are silenced for it.
    """
    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL)
    client.close()  # type: ignore[attr-defined]
    if cluster is not None:
        cluster.close()  # type: ignore[attr-defined]


def run(args: argparse.Namespace) -> int:
    """Discover, submit, report, summarise."""
    from kctrack.exceptions import KctrackError

    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise KctrackError(
            "kctrack batch runs on Dask: pip install 'dask[distributed]' "
            "(or '.[batch]' in kctrack's clone)"
        ) from None
    from kctrack.exceptions import InputError
    from kctrack.trial.batch import (
        discover,
        memory_limit,
        outputs_among_inputs,
        run_batch,
        write_summary,
    )

    jobs = discover(args.root, args.static_name)
    out = Path(args.out)
    among = outputs_among_inputs(jobs, out)
    if among is not None:
        raise InputError(
            f"--out would put the outputs of {among.relative} among its inputs; give a folder "
            "outside every trial (e.g. beside the session)",
            out,
        )
    out.mkdir(parents=True, exist_ok=True)
    statics = sum(j.is_static for j in jobs)
    print(f"kctrack: {len(jobs)} trial(s) under {args.root}, {statics} static", file=sys.stderr)
    if args.scheduler:
        client, cluster = Client(args.scheduler), None
    else:
        workers = args.workers or min(os.cpu_count() or 1, len(jobs))
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            memory_limit=memory_limit(workers),
            silence_logs=logging.CRITICAL,  # no worker's traceback at shutdown
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",
        )
        client = Client(cluster)
    try:
        if client.dashboard_link and _has_bokeh():
            print(f"kctrack: Dask dashboard at {client.dashboard_link}", file=sys.stderr)

        def report(r) -> None:  # noqa: ANN001
            extra = f" ({r.reason})" if r.reason else ""
            print(f"kctrack: {r.trial}: {r.status}{extra}, {r.seconds:.1f} s", file=sys.stderr)

        results = run_batch(jobs, out, client, args.force, report)
    finally:
        _shut_down(client, cluster)
    summary = write_summary(out, results)
    counts = {s: sum(r.status == s for r in results) for s in ("ok", "failed", "skipped")}
    if counts["skipped"] == len(results):
        print("kctrack: nothing to do: every trial's outputs are up to date", file=sys.stderr)
    print(
        f"kctrack: {counts['ok']} ok, {counts['failed']} failed, {counts['skipped']} skipped; "
        f"wrote {summary}"
    )
    return 0
