"""``snake-sweep``: parameter sweeps of the offline experiment on Dask distributed.

    snake-sweep SPEC.yaml --out DIR [--scheduler ADDRESS] [--workers N] [--resume]
                [--connect-timeout S] [--no-figure] [--quiet]

Reads and checks the SPEC (:mod:`snake_study.sweep_spec`; nothing runs when it is bad),
warms numba's on-disk cache once in this process (concurrent cold compiles in many processes
can crash), then runs every controller at every point as one Dask task each
(:func:`snake_study.sweep_task.run_point`):

* without ``--scheduler`` (and without ``DASK_SCHEDULER_ADDRESS``) on a LocalCluster of
  ``--workers`` processes (default: the CPU count), one thread each, on loopback only (its
  HTTP endpoint too, on a free port);
* with ``--scheduler tcp://HOST:PORT`` (or ``DASK_SCHEDULER_ADDRESS``) on that cluster, whose
  workers have the suite installed; an address that does not answer, or a scheduler that no
  worker joins, fails within ``--connect-timeout`` (20 s) + 30 s with a message naming it.

Workers run with one BLAS thread (the variables of
:data:`snake_study.sweep_task.BLAS_VARIABLES` set to 1). Each finished run is appended to
``DIR/results.csv`` and flushed to disk at once, so a killed sweep loses only the runs that
were in progress; ``--resume`` skips the runs already there. A progress line on stderr shows
the runs done out of the total and an ETA. At the end ``DIR/claims.md`` and
``DIR/claims.png`` (:mod:`snake_study.sweep_claims`) say where the paper's claims hold.

Also written: ``DIR/spec.yaml`` (the SPEC as read) and ``DIR/points/<point>.yaml``, the
--config document of each point, so that ``snake-experiment --config DIR/points/<point>.yaml``
repeats a row.

Exit codes: 0 every run done; 1 some runs failed to complete (a worker died, an error
in a task) or the scheduler could not be reached; 2 bad arguments or a bad SPEC.
"""

from __future__ import annotations

import argparse
import csv
import logging
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from snake_controller.errors import ControllerError
from snake_node_kit.cli import int_at_least, positive_float

from .sweep_claims import write_claims
from .sweep_results import RESULTS_FILE, read_results
from .sweep_spec import SweepSpec, SweepSpecError, load_spec
from .sweep_task import BLAS_VARIABLES, WINDOW_METRICS, run_point, warm_up, window_column

__all__ = [
    "CLAIM_WINDOWS_S",
    "DEFAULT_CONNECT_TIMEOUT_S",
    "RESULTS_FILE",
    "SweepError",
    "SweepProgress",
    "build_parser",
    "connect",
    "main",
    "read_results",
    "results_columns",
    "run_sweep",
]

#: The claims' windows, as run durations [s]: second half of a 30 s run, of a 60 s run.
CLAIM_WINDOWS_S = (30.0, 60.0)
#: Seconds to wait for a scheduler to answer.
DEFAULT_CONNECT_TIMEOUT_S = 20.0
#: Seconds to wait, once connected, for a first worker.
WORKER_WAIT_S = 30.0


class SweepError(RuntimeError):
    """The sweep cannot go on: a scheduler that does not answer, an unusable DIR."""


def results_columns(spec: SweepSpec, numeric: Sequence[str]) -> list[str]:
    """Columns of results.csv: point, the swept keys, controller, the numeric summary keys,
    the window columns the duration covers, error."""
    cols = ["point", *spec.keys, "controller", *numeric]
    for w in CLAIM_WINDOWS_S:
        if w <= spec.duration_s * (1.0 + 1e-12):
            cols += [window_column(w, m) for m in WINDOW_METRICS]
    return [*cols, "error"]


def _value_cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


class SweepProgress:
    """Progress line on stderr: ``N/M runs done``, elapsed and ETA (rewritten on a terminal)."""

    def __init__(self, total: int, skipped: int, stream=None, quiet: bool = False) -> None:
        self.total = total
        self.done = skipped
        self.skipped = skipped
        self.failed = 0
        self.t0 = time.perf_counter()
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.quiet = quiet

    @staticmethod
    def clock(s: float) -> str:
        s = max(0, round(s))
        return f"{s // 3600:d}:{s % 3600 // 60:02d}:{s % 60:02d}"

    def line(self) -> str:
        """The current progress text."""
        elapsed = time.perf_counter() - self.t0
        ran = self.done - self.skipped
        left = self.total - self.done
        eta = "?" if ran == 0 else self.clock(elapsed / ran * left)
        extra = f", {self.skipped} from before" if self.skipped else ""
        extra += f", {self.failed} failed" if self.failed else ""
        return (f"snake-sweep: {self.done}/{self.total} runs done{extra}, "
                f"elapsed {self.clock(elapsed)}, ETA {eta}")

    def update(self, ok: bool = True) -> None:
        """One more run done (``ok``) or failed."""
        if ok:
            self.done += 1
        else:
            self.failed += 1
        if self.quiet:
            return
        end = self.done + self.failed >= self.total
        if self.tty:
            self.stream.write("\r" + self.line() + ("\n" if end else ""))
        else:
            self.stream.write(self.line() + "\n")
        self.stream.flush()


def connect(scheduler: str | None, workers: int, timeout_s: float):
    """``(client, cluster)``: a client of the scheduler at ``scheduler``, or of a new loopback
    LocalCluster of ``workers`` one-thread processes (``cluster`` is then returned to be closed).

    Raises :class:`SweepError` naming the address when it does not answer within
    ``timeout_s`` or no worker joins within :data:`WORKER_WAIT_S`.
    """
    from distributed import Client, LocalCluster

    if scheduler is None:
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
            scheduler_port=0, dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR,
            env={v: "1" for v in BLAS_VARIABLES},
        )
        return Client(cluster, timeout=timeout_s), cluster
    try:
        client = Client(scheduler, timeout=timeout_s)
    except (OSError, TimeoutError, ValueError) as exc:
        raise SweepError(f"cannot reach the Dask scheduler at {scheduler!r} (waited at most "
                         f"{timeout_s:g} s): {exc}") from exc
    try:
        client.wait_for_workers(1, timeout=WORKER_WAIT_S)
    except (OSError, TimeoutError) as exc:
        client.close()
        raise SweepError(f"the Dask scheduler at {scheduler!r} has no worker (none joined "
                         f"within {WORKER_WAIT_S:g} s)") from exc
    return client, None


def _write_point_files(spec: SweepSpec, out: Path, spec_text: str) -> None:
    import yaml

    out.mkdir(parents=True, exist_ok=True)
    (out / "spec.yaml").write_text(spec_text)
    pdir = out / "points"
    pdir.mkdir(exist_ok=True)
    for p in spec.points:
        f = pdir / f"{p.point_id}.yaml"
        if not f.exists():
            f.write_text(f"# sweep point {p.point_id}: " + ", ".join(
                f"{k} = {c}" for k, c in zip(p.values, p.cells(), strict=True)) + "\n"
                + yaml.safe_dump(p.document, sort_keys=False))


def run_sweep(spec: SweepSpec, out: Path, *, client, resume: bool = False,
              progress: SweepProgress | None = None, numeric: Sequence[str]) -> int:
    """Run the runs of ``spec`` not yet in ``out/results.csv`` on ``client``; append each
    finished one to the file (flushed and synced). Returns the number of runs that failed to
    complete (they are not written, so a resume runs them again).

    Raises :class:`SweepError` when results.csv exists without ``resume`` or has other
    columns than this spec gives.
    """
    from distributed import as_completed

    cols = results_columns(spec, numeric)
    path = out / RESULTS_FILE
    done: set[tuple[str, str]] = set()
    if path.exists() and path.stat().st_size > 0:
        if not resume:
            raise SweepError(f"{str(path)!r} exists: pass --resume to continue that sweep, "
                             "or choose another --out")
        header, rows = read_results(path)
        if header != cols:
            missing = [c for c in cols if c not in header]
            extra = [c for c in header if c not in cols]
            raise SweepError(f"{str(path)!r} has other columns than this SPEC gives "
                             f"(missing {missing}, extra {extra}): it is another sweep; "
                             "choose another --out")
        done = {(r["point"], r["controller"]) for r in rows}
        fh = path.open("a", newline="")
    else:
        fh = path.open("w", newline="")
        csv.writer(fh).writerow(cols)
        fh.flush()
    todo = [(p, k) for p in spec.points for k in spec.controllers
            if (p.point_id, k) not in done]
    skipped = spec.n_runs - len(todo)
    if progress is None:
        progress = SweepProgress(spec.n_runs, skipped, quiet=True)
    progress.done = progress.skipped = skipped
    writer = csv.writer(fh)
    failed = 0
    try:
        futures = {}
        for p, kind in todo:
            fut = client.submit(run_point, p.document, kind, spec.duration_s, CLAIM_WINDOWS_S,
                                key=f"snake-run-{p.point_id}-{kind}", pure=False, retries=0)
            futures[fut] = (p, kind)
        for fut in as_completed(futures):
            p, kind = futures[fut]
            try:
                res = fut.result()
            except Exception as exc:  # noqa: BLE001 - a worker died or the task raised
                failed += 1
                print(f"snake-sweep: run {kind} at point {p.point_id} did not complete: "
                      f"{type(exc).__name__}: {exc}", file=sys.stderr)
                progress.update(ok=False)
                continue
            vals = res["values"]
            row = [p.point_id, *p.cells(), kind]
            row += [_value_cell(vals.get(c)) for c in cols[len(row):-1]]
            row.append(res["error"])
            writer.writerow(row)
            fh.flush()
            os.fsync(fh.fileno())
            progress.update()
    finally:
        fh.close()
    return failed


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``snake-sweep``."""
    ap = argparse.ArgumentParser(
        prog="snake-sweep",
        description="Run the offline experiment over a grid of settings on Dask distributed; "
                    "write DIR/results.csv and DIR/claims.md (docs/sweeps.md).",
    )
    ap.add_argument("spec", type=Path, metavar="SPEC.yaml", help="the sweep (docs/sweeps.md)")
    ap.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    ap.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="an existing Dask scheduler, tcp://HOST:PORT (default: "
                         "$DASK_SCHEDULER_ADDRESS, else a local cluster on loopback)")
    ap.add_argument("--workers", type=int_at_least(1), default=None, metavar="N",
                    help="worker processes of the local cluster (default: the CPU count)")
    ap.add_argument("--resume", action="store_true",
                    help="continue the sweep in DIR: skip the runs already in results.csv")
    ap.add_argument("--connect-timeout", type=positive_float("s"),
                    default=DEFAULT_CONNECT_TIMEOUT_S, metavar="S",
                    help="seconds to wait for the scheduler "
                         f"(default {DEFAULT_CONNECT_TIMEOUT_S:g})")
    ap.add_argument("--no-figure", action="store_true", help="claims.md without claims.png")
    ap.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``snake-sweep``; returns the exit status (argparse errors exit 2)."""
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.out.exists() and not args.out.is_dir():
        ap.error(f"argument --out: {str(args.out)!r} exists and is not a directory")
    try:
        spec_text = args.spec.read_text()
    except OSError as exc:
        ap.error(f"cannot read SPEC {str(args.spec)!r}: {exc}")
    try:
        spec = load_spec(args.spec)
    except SweepSpecError as exc:
        ap.error(str(exc))
    results = args.out / RESULTS_FILE
    if results.exists() and results.stat().st_size > 0 and not args.resume:
        ap.error(f"{str(results)!r} exists: pass --resume to continue that sweep, or choose "
                 "another --out")
    scheduler = args.scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or None
    if scheduler is not None and args.workers is not None:
        ap.error("argument --workers: only for the local cluster (not with --scheduler or "
                 "DASK_SCHEDULER_ADDRESS)")
    workers = args.workers or os.cpu_count() or 1
    say = (lambda s: None) if args.quiet else (lambda s: print(s, file=sys.stderr, flush=True))
    where = f"scheduler {scheduler}" if scheduler else f"a local cluster of {workers} workers"
    say(f"snake-sweep: {len(spec.points)} points x {len(spec.controllers)} controllers = "
        f"{spec.n_runs} runs of {spec.duration_s:g} s on {where}")

    client = cluster = None
    try:
        try:
            client, cluster = connect(scheduler, workers, args.connect_timeout)
        except SweepError as exc:
            print(f"snake-sweep: {exc}", file=sys.stderr)
            return 1
        # before any task: compile once here, the workers then load the cached kernels
        t0 = time.perf_counter()
        try:
            kinds = warm_up(spec.points[0].document, spec.controllers)
        except ControllerError as exc:  # a plugin that does not build or breaks the contract
            print(f"snake-sweep: error: {exc}", file=sys.stderr)
            return 2
        numeric: list[str] = []
        for keys in kinds.values():
            numeric += [k for k in keys if k not in numeric]
        say(f"snake-sweep: numba cache warm ({time.perf_counter() - t0:.1f} s)")
        _write_point_files(spec, args.out, spec_text)
        progress = SweepProgress(spec.n_runs, 0, quiet=args.quiet)
        try:
            failed = run_sweep(spec, args.out, client=client, resume=args.resume,
                               progress=progress, numeric=numeric)
        except SweepError as exc:
            print(f"snake-sweep: {exc}", file=sys.stderr)
            return 1
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()


    claims = write_claims(spec, args.out, figure=not args.no_figure)
    say(f"snake-sweep: wrote {results} and {claims}")
    if failed:
        print(f"snake-sweep: {failed} runs did not complete; run again with --resume",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
