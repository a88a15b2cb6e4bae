"""Command line: ``python -m pipeline <command>``.

Every user-facing failure is a :class:`pipeline.errors.PipelineError`: one line per problem on
stderr and its exit code (2: the input or the request is wrong, e.g. a malformed study, a
parameter outside the domain, an output directory that holds another run, an unknown case id;
1: a recording or a run failed).  130 after Ctrl-C, 143 after SIGTERM.  No tracebacks.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import os
import shlex
import shutil
import signal
import subprocess
import sys
from pathlib import Path

from . import interrupts
from .errors import MissingDependency, PipelineError, RecordingError, UsageError, one_line

__all__ = ["main"]


#: The modules each command imports when it runs, loaded first with signals held back: an
#: interrupt raised inside an extension module's initialisation can abort the process (ruckig's
#: nanobind module: std::terminate, exit -6) or be swallowed as an ImportError.
COMMAND_MODULES = {
    "paper": ("pipeline.paper",),
    "run": ("pipeline.run.runner", "pipeline.study", "pipeline.verdicts"),
    "report": ("pipeline.report",),
    "view": ("pipeline.recording", "pipeline.recording.read"),
}


def _paper(args) -> int:
    # the commands import their modules when they run: `python -m pipeline --help` stays fast
    from .paper import format_table, reproduction_table

    df = reproduction_table()
    print(format_table(df))
    n_ok = int((df["reproduced"] == "reproduced").sum())
    print(f"\n{n_ok} of {len(df)} claims reproduced")
    return 0


def _run(args) -> int:
    from .run.runner import run_study
    from .rundir import output_dir
    from .study import load_study
    from .verdicts import run_lines

    try:
        study = load_study(args.study, invalid=args.invalid)
        if args.dry_run:
            print(study.describe(k=args.show))
            return 0
    except KeyboardInterrupt as err:  # while a large grid expands: nothing has been written yet
        print("interrupted before the run started: nothing was written", file=sys.stderr)
        return interrupts.exit_code(err)
    if args.force:
        _remove_run(output_dir(study, args.out))
    summary = run_study(study, args.out, workers=args.workers, backend=args.backend,
                        scheduler=args.scheduler, resume=args.resume,
                        recordings=not args.no_recordings)
    counts = ", ".join(f"{v} {k}" for k, v in sorted(summary.counts.items()))
    print(f"{study.name}: {summary.n_cases} cases ({counts}) in {summary.seconds:.1f} s -> "
          f"{summary.out}")
    for line in run_lines(summary.out):  # the last lines: how it compares at the same times
        print(f"{study.name}: {line}")
    return 0


def _remove_run(out: Path) -> None:
    """Delete a previous run directory (only one that holds a run)."""
    from .rundir import MANIFEST, SHARDS

    if not out.exists():
        return
    if not ((out / MANIFEST).exists() or (out / SHARDS).exists()):
        raise UsageError(f"--force: {out} exists but holds no run (no {MANIFEST}); not deleting it")
    shutil.rmtree(out)


def _checked_name(name: str) -> str:
    """NAME of ``report``/``view``: a study name (it names data/<name> and reports/<name>, and
    must not reach outside them)."""
    from .study.names import name_problem

    problem = name_problem(name)
    if problem:
        raise UsageError(f"NAME: {problem} (a study's name; give a run directory with "
                         "--data or --out)")
    return name


def _report(args) -> int:
    from .report import build_report

    name = _checked_name(args.name)
    data = Path(args.data) if args.data else Path("data") / name
    out = Path(args.out) if args.out else Path("reports") / name
    paths = build_report(data, out)
    print(f"{paths['html']}\n{paths['markdown']}")
    return 0


def _view(args) -> int:
    from . import recording
    from .recording.read import rrd_reader
    from .rundir import RECORDINGS, SHARDS, VIEWS

    name = _checked_name(args.name)
    for flag, value in (("--web-port", args.web_port), ("--grpc-port", args.grpc_port)):
        if value is not None and not args.web:
            raise UsageError(f"{flag} {value}: only with --web (the web viewer's ports)")
    if args.web and args.web_port is not None and args.web_port == args.grpc_port:
        raise UsageError(f"--grpc-port {args.grpc_port}: must differ from --web-port")
    out = Path(args.out) if args.out else Path("data") / name
    files = sorted((out / RECORDINGS).glob("chunk-*.rrd"))
    if not files:
        raise UsageError(f"{out / RECORDINGS}: no recordings (was the study run with "
                          "--no-recordings, or not run yet?)")
    for f in files:  # a damaged file is one line here, not the viewer's
        try:
            rrd_reader(f)
        except RecordingError as err:
            raise UsageError(str(err)) from None
    ids = list(args.case or [])
    df = _results(out) if (ids or args.query or args.best) else None
    unknown = [c for c in ids if c not in set(df["case_id"])] if ids else []
    if unknown:
        raise UsageError(f"--case {unknown[0]}: no such case in {out / SHARDS} "
                         f"({len(df)} cases; list them with --query or read the table)")
    n_skipped = 0
    if df is not None and "status" in df:  # outside the domain ([grid] invalid): not recorded
        skipped = df["status"].eq("invalid")
        given = [c for c in ids if c in set(df.loc[skipped, "case_id"])]
        if given:
            raise UsageError(f"--case {given[0]}: status invalid (outside the domain, not solved "
                             "and not recorded; its message says why)")
        df, n_skipped = df[~skipped], int(skipped.sum())
    if args.query or args.best:
        if args.query:
            df_all = df
            try:
                df = df.query(args.query)
            except Exception as err:
                raise UsageError(f"--query {args.query!r}: {err}".splitlines()[0]) from None
            if df.empty:
                left = (f", besides {n_skipped} invalid ones: outside the domain, not recorded"
                        if n_skipped else "")
                raise UsageError(f"--query {args.query!r}: no case matches ({len(df_all)} cases "
                                 f"in {out / SHARDS}{left})")
        if args.best:
            col, _, direction = args.best.partition(":")
            if col not in df.columns:
                raise UsageError(f"--best {col!r}: no such column (see results.parquet)")
            df = df.sort_values(col, ascending=direction != "max", na_position="last")
        ids += df["case_id"].head(args.limit).tolist()
    if ids:
        tag = hashlib.sha256("\n".join(ids).encode()).hexdigest()[:10]
        subset = out / VIEWS / f"subset-{tag}.rrd"
        subset.parent.mkdir(exist_ok=True)
        recording.extract_cases(files, ids, subset)
        print(f"{len(ids)} cases -> {subset}", file=sys.stderr)
        files = [subset]
    for flag, port in (("--web-port", args.web_port), ("--grpc-port", args.grpc_port)):
        if args.web and port is not None and recording.busy_ports([port]):
            raise UsageError(f"{flag} {port}: the port is in use on 127.0.0.1 (another viewer?): "
                             f"give another one, or omit {flag} for a free one")
    ports = {}
    if args.web:  # free ports unless given: a second viewer does not collide with the first
        free = recording.free_ports(2)
        ports = dict(web_viewer_port=args.web_port or free[0], grpc_port=args.grpc_port or free[1])
    cmd = recording.viewer_command(files, web=args.web, **ports)
    print(" ".join(shlex.quote(c) for c in cmd))
    if args.web:
        print(f"web viewer: {recording.web_viewer_url(**ports)}", file=sys.stderr)
    if args.print_only:
        return 0
    return subprocess.call(cmd, env=_viewer_env())


def _viewer_env() -> dict:
    """The caller's environment for the viewer: without the ``RUST_LOG=off`` that
    ``python -m pipeline`` set for itself (``pipeline/__main__.py``)."""
    env = dict(os.environ)
    if env.pop("PIPELINE_RUST_LOG_OFF", None):
        env.pop("RUST_LOG", None)
    return env


def _results(out: Path):
    """The run's results table; a missing or damaged shard is one line."""
    from .rundir import SHARDS, read_results

    try:
        return read_results(out, columns=None)
    except Exception as err:  # pyarrow raises many types for a damaged shard
        raise UsageError(f"{out / SHARDS}: unreadable: {one_line(err)}") from None


def _interrupted(command, code: int) -> int:
    after = {None: ": nothing was written",
             "run": ": complete chunks are kept; continue with --resume"}.get(command, "")
    print(f"interrupted{after}", file=sys.stderr)
    return code


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: an integer >= 1 is required")
    return value


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r}: a TCP port from 1 to 65535 is required")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m pipeline",
        description="IOSTV-HF via-point trajectories: reproduce the article, run studies, "
        "record and report.",
        epilog="exit codes: 0 done; 2 bad input or request (one line per problem); 1 a run or "
        "a recording that could not write everything (resumable); 130 Ctrl-C; 143 SIGTERM.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    p = sub.add_parser("paper", help="print the reproduction table of the article's claims")
    p.set_defaults(func=_paper)

    p = sub.add_parser("run", help="run a study: results table, recordings, manifest",
                       description="Solve every case of a study file in parallel; writes "
                       "data/<name>/results.parquet (shards), recordings/ and manifest.json.")
    p.add_argument("study", help="the study file (TOML), e.g. studies/paper.toml")
    p.add_argument("--out", help="output directory (default: data/<name>)")
    p.add_argument("--workers", type=_positive, help="worker processes (default: all cores)")
    p.add_argument("--backend", choices=["process", "dask"], default="process",
                   help="process pool (default) or dask.distributed")
    p.add_argument("--scheduler", help="dask scheduler address (default: a LocalCluster)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted run")
    p.add_argument("--no-recordings", action="store_true", help="tables only, no .rrd files")
    p.add_argument("--force", action="store_true", help="replace a previous run in the output dir")
    p.add_argument("--dry-run", action="store_true", help="print the grid size and first cases")
    p.add_argument("--show", type=_positive, default=5, help="cases shown by --dry-run (default 5)")
    p.add_argument("--invalid", choices=["refuse", "skip"],
                   help="cases outside the model's domain: refuse the whole study (the default, "
                   "and the message says the valid range of each swept input at the first such "
                   "case) or skip them (rows with status 'invalid' and the reason; the rest "
                   "run). Overrides the study's [grid] invalid")
    p.set_defaults(func=_run)

    p = sub.add_parser("report", help="build reports/<name>/index.html and report.md",
                       description="Turn data/<name>/ (results, manifest) into a self-contained "
                       "HTML report and a Markdown report under reports/<name>/.")
    p.add_argument("name", help="study name (data/<name>)")
    p.add_argument("--data", help="run directory (default: data/<name>)")
    p.add_argument("--out", help="report directory (default: reports/<name>)")
    p.set_defaults(func=_report)

    p = sub.add_parser("view", help="open a run's recordings (or a subset) in the Rerun viewer",
                       description="Open data/<name>/recordings in the Rerun viewer; with --case, "
                       "--query or --best, only the chosen cases (written to a small file).")
    p.add_argument("name", help="study name (data/<name>)")
    p.add_argument("--out", help="run directory (default: data/<name>)")
    p.add_argument("--case", action="append", help="a case id (repeatable)")
    p.add_argument("--query", help="pandas query on results.parquet, e.g. 'status == \"exact\"'")
    p.add_argument("--best", metavar="COLUMN[:max]",
                   help="sort by a column (ascending; ':max' for descending), e.g. overshoot")
    p.add_argument("--limit", type=_positive, default=20,
                   help="cases taken by --query/--best (20)")
    p.add_argument("--web", action="store_true", help="serve the web viewer (no display needed)")
    p.add_argument("--web-port", type=_port, metavar="PORT",
                   help="with --web: the viewer's HTTP port (default: a free one)")
    p.add_argument("--grpc-port", type=_port, metavar="PORT",
                   help="with --web: the recordings' gRPC port (default: a free one)")
    p.add_argument("--print", dest="print_only", action="store_true",
                   help="only write the subset and print the viewer command")
    p.set_defaults(func=_view)
    return parser


def main(argv: list[str] | None = None) -> int:
    command = None
    own = None  # the caller's handlers, when this call installs its own (a library caller)
    if (not interrupts.installed()
            and signal.getsignal(signal.SIGINT) is signal.default_int_handler):
        own = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
        if interrupts.install():
            interrupts.clear()
        else:  # not the main thread: Python's own handling stays
            own = None
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        command = args.command
        with interrupts.deferred():  # raised once the imports are done
            for module in COMMAND_MODULES.get(command, ()):
                importlib.import_module(module)
        code = args.func(args)
        if code == 0:
            interrupts.check()  # a signal whose exception library code swallowed: not done
        return code
    except PipelineError as err:
        for line in err.lines():
            print(err.prefix + line, file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt as err:  # Ctrl-C (130) or SIGTERM (143, errors.Terminated)
        return _interrupted(command, interrupts.exit_code(err))
    except ImportError as err:
        if interrupts.received() is not None:  # a signal while an extension module imported
            return _interrupted(command, interrupts.exit_code())
        missing = MissingDependency.of(err)  # e.g. pandas: not the Python nox installed into
        if missing is None:
            raise
        print(missing.prefix + str(missing), file=sys.stderr)
        return missing.exit_code
    except BrokenPipeError:
        return 1
    finally:
        for s, handler in (own or {}).items():
            signal.signal(s, handler)
