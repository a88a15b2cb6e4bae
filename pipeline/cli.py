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
    "run": ("pipeline.run.runner", "pipeline.run.tally", "pipeline.study", "pipeline.verdicts"),
    "report": ("pipeline.report",),
    "view": ("pipeline.recording", "pipeline.recording.read"),
    "export": ("pipeline.run.export", "pipeline.run.export_files"),
}

#: The option that names the run directory in every command; outputs are ``--out``.
RUN_DIR = "--data"
#: Seconds the viewer's processes get to end after SIGTERM before SIGKILL.
VIEWER_GRACE = 5.0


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
    from .run.tally import run_line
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
    run_dir = _run_dir(args)
    if args.force:
        _remove_run(output_dir(study, run_dir))
    summary = run_study(study, run_dir, workers=args.workers, backend=args.backend,
                        scheduler=args.scheduler, resume=args.resume,
                        recordings=not args.no_recordings)
    print(run_line(study, summary))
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
                         f"{RUN_DIR})")
    return name


def _run_dir(args) -> str | None:
    """The run directory the command was given (``--data``), or by its old spelling (``--out``
    of ``run`` and ``view``: accepted for this release, with a one-line hint)."""
    old = getattr(args, "old_out", None)
    if old is None:
        return args.data
    if args.data is not None:
        raise UsageError(f"--out {old}: the old spelling of {RUN_DIR}; give {RUN_DIR} alone")
    print(f"hint: `{args.command} --out DIR` is now `{args.command} {RUN_DIR} DIR` (the run "
          f"directory in every command); --out goes in the next release", file=sys.stderr)
    return old


def _run_path(args, name: str) -> Path:
    """The run directory of ``report``, ``view``, ``export``: given, else data/<name>."""
    given = _run_dir(args)
    return Path(given) if given else Path("data") / name


def _report(args) -> int:
    from .report import build_report

    name = _checked_name(args.name)
    data = _run_path(args, name)
    out = Path(args.out) if args.out else Path("reports") / name
    paths = build_report(data, out)
    print(f"{paths['html']}\n{paths['markdown']}")
    return 0


def _view(args) -> int:
    from . import recording
    from .recording.read import rrd_reader
    from .rundir import RECORDINGS, VIEWS

    name = _checked_name(args.name)
    for flag, value in (("--web-port", args.web_port), ("--grpc-port", args.grpc_port)):
        if value is not None and not args.web:
            raise UsageError(f"{flag} {value}: only with --web (the web viewer's ports)")
    if args.web and args.web_port is not None and args.web_port == args.grpc_port:
        raise UsageError(f"--grpc-port {args.grpc_port}: must differ from --web-port")
    out = _run_path(args, name)
    files = sorted((out / RECORDINGS).glob("chunk-*.rrd"))
    if not files:
        raise UsageError(f"{out / RECORDINGS}: no recordings (was the study run with "
                          "--no-recordings, or not run yet?)")
    for f in files:  # a damaged file is one line here, not the viewer's
        try:
            rrd_reader(f)
        except RecordingError as err:
            raise UsageError(str(err)) from None
    ids = _chosen(out, args) if (args.case or args.query or args.best) else []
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
    # the web viewer starts without the files and is sent them (recording.send_to_viewer: a
    # server that loads files itself keeps a core busy); --print shows a command that opens them
    served = args.web and not args.print_only
    cmd = recording.viewer_command([] if served else files, web=args.web, **ports)
    print(" ".join(shlex.quote(c) for c in cmd))
    if args.web:
        print(f"web viewer: {recording.web_viewer_url(**ports)}", file=sys.stderr)
    if args.print_only:
        return 0
    return _run_viewer(cmd, (files, ports["grpc_port"]) if served else None)


def _run_viewer(cmd: list[str], send: tuple[list[Path], int] | None = None) -> int:
    """Run the viewer in a process group of its own (and, for a web viewer, ``send = (files,
    grpc_port)``: send it the files once it listens) and wait for it; whatever ends the wait (the
    viewer's exit, Ctrl-C, SIGTERM, a failed send) ends every process of that group too: the
    ``rerun`` wrapper's servers do not outlive this command."""
    from . import recording

    proc = subprocess.Popen(cmd, env=_viewer_env(), start_new_session=True)
    print(f"viewer: pid {proc.pid} (its process group); this command: pid {os.getpid()} "
          "(Ctrl-C or SIGTERM ends both)", file=sys.stderr, flush=True)
    try:
        if send is not None:
            files, grpc_port = send
            recording.serve_files(proc, files, grpc_port)
            print(f"web viewer: {len(files)} recording file{'s' * (len(files) != 1)} sent",
                  file=sys.stderr, flush=True)
        return proc.wait()
    finally:
        with interrupts.deferred():  # a second signal waits until the group is gone
            _end_group(proc)


def _end_group(proc: subprocess.Popen) -> None:
    """SIGTERM to the viewer's process group, SIGKILL to what is left after
    :data:`VIEWER_GRACE` seconds; returns once no process of the group is left."""
    import time  # only when a viewer ran: `--help` stays fast

    pgid = proc.pid  # start_new_session: the group's id is the leader's pid
    for sig, grace in ((signal.SIGTERM, VIEWER_GRACE), (signal.SIGKILL, VIEWER_GRACE)):
        try:
            os.killpg(pgid, sig)
        except ProcessLookupError:
            return
        deadline = time.monotonic() + grace
        while time.monotonic() < deadline:
            proc.poll()  # reap the leader: a zombie still counts as a member
            try:
                os.killpg(pgid, 0)
            except ProcessLookupError:
                return
            time.sleep(0.05)


def _chosen(out: Path, args, solved=None, limit=None, motions=False) -> list[str]:
    """The case ids ``--case``, ``--query`` and ``--best`` choose from the run's results, in
    order: the given ids (each must exist and have been solved), then the query's matches
    sorted by ``--best`` (``limit`` of them; rows whose status is not in ``solved`` are not
    candidates, when given; ``motions``: a robot study's motion ids, ``problem_id``, count as
    ids).  One line for an unknown id, a bad query or an empty choice."""
    from .rundir import SHARDS

    df = _results(out)
    ids = list(args.case or [])
    known = set(df["case_id"]) | (set(df["problem_id"]) if motions and "problem_id" in df else set())
    unknown = [c for c in ids if c not in known]
    if unknown:
        raise UsageError(f"--case {unknown[0]}: no such case in {out / SHARDS} "
                         f"({len(df)} cases; list them with --query or read the table)")
    n_skipped = 0
    if "status" in df:  # outside the domain ([grid] invalid): not solved, not recorded
        skipped = df["status"].eq("invalid")
        given = [c for c in ids if c in set(df.loc[skipped, "case_id"])]
        if given:
            raise UsageError(f"--case {given[0]}: status invalid (outside the domain, not solved "
                             "and not recorded; its message says why)")
        df, n_skipped = df[~skipped], int(skipped.sum())
    if not (args.query or args.best):
        return ids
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
    if solved is not None and "status" in df:
        matched = len(df)
        df = df[df["status"].isin(solved)]
        if df.empty:
            raise UsageError(f"{_what(args)}: none of the {matched} cases chosen was solved "
                             f"(status {' or '.join(solved)})")
    if args.best:
        col, _, direction = args.best.partition(":")
        if col not in df.columns:
            raise UsageError(f"--best {col!r}: no such column (see results.parquet)")
        df = df.sort_values(col, ascending=direction != "max", na_position="last")
    if motions and "problem_id" in df and "joint_name" in df:  # a motion's joints: one choice
        df = df.drop_duplicates("problem_id")
    return ids + df["case_id"].head(limit or args.limit).tolist()


def _what(args) -> str:
    return " ".join(f"{flag} {value!r}" for flag, value in (("--query", args.query),
                                                            ("--best", args.best)) if value)


def _export(args) -> int:
    from .core.sampling import check_rate
    from .errors import RunError
    from .run.export import OK_STATUS, export_motions, motion_ids
    from .run.export_files import EXTENSIONS, write_export
    from .rundir import MANIFEST, read_manifest

    name = _checked_name(args.name)
    rate = check_rate(args.rate, "--rate")
    if args.query is not None and not args.query.strip():
        raise UsageError("--query '': an empty query (a pandas query on the results, e.g. "
                         "'status == \"exact\"')")
    if not (args.case or args.query or args.best):
        raise UsageError("export: choose the cases with --case ID, --query Q or --best COLUMN")
    run_dir = _run_path(args, name)
    if not (run_dir / MANIFEST).is_file():
        raise UsageError(f"{run_dir}: no run here (no {MANIFEST}; run the study first, or give "
                         f"its run directory with {RUN_DIR})")
    ids = _chosen(run_dir, args, solved=OK_STATUS, limit=args.limit or (1 if args.best else None),
                  motions=True)
    df = _results(run_dir)
    motions = export_motions(df, ids, args.method, rate)
    try:
        study = str((read_manifest(run_dir) or {}).get("study") or name)
    except (OSError, ValueError) as err:
        raise RunError(f"{run_dir / MANIFEST}: unreadable: {one_line(err)}") from None
    cases = motion_ids(df, ids)
    tag = (cases[0] if len(cases) == 1 else
           f"{len(cases)}-cases-{hashlib.sha256(chr(10).join(cases).encode()).hexdigest()[:10]}")
    out = Path(args.out) if args.out else (
        Path("exports") / name / f"{tag}-{args.method}-{rate:g}hz{EXTENSIONS[args.format]}")
    write_export(out, motions, args.format, study, rate)
    samples = sum(m.t.size for m in motions)
    print(f"{len(motions)} case{'s' * (len(motions) != 1)} ({args.method}, {rate:g} Hz, "
          f"{samples} samples) -> {out}")
    return 0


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
    p.add_argument(RUN_DIR, dest="data", metavar="DIR",
                   help="the run directory it writes (default: data/<name>)")
    p.add_argument("--out", dest="old_out", help=argparse.SUPPRESS)  # the old --data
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
    p.add_argument(RUN_DIR, dest="data", metavar="DIR", help="run directory (default: data/<name>)")
    p.add_argument("--out", help="report directory (default: reports/<name>)")
    p.set_defaults(func=_report)

    p = sub.add_parser("view", help="open a run's recordings (or a subset) in the Rerun viewer",
                       description="Open data/<name>/recordings in the Rerun viewer; with --case, "
                       "--query or --best, only the chosen cases (written to a small file).")
    p.add_argument("name", help="study name (data/<name>)")
    p.add_argument(RUN_DIR, dest="data", metavar="DIR", help="run directory (default: data/<name>)")
    p.add_argument("--out", dest="old_out", help=argparse.SUPPRESS)  # the old --data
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
                   help="only write the subset and print the viewer command (with --web: "
                        "one that opens the files itself; `view --web` starts the server "
                        "without them and sends them, which keeps it idle)")
    p.set_defaults(func=_view)

    p = sub.add_parser("export", help="write chosen cases sampled at a control rate (CSV, NPZ, "
                       "JSON, ROS JointTrajectory)",
                       description="Solve the chosen cases of data/<name> again (exactly, from "
                       "their rows) and write them sampled at --rate: positions, velocities, "
                       "accelerations and jerks of every joint, with units, joint names, the "
                       "study, the case ids and the package version.  A robot study's case is "
                       "the whole motion (radians); a 1-DOF study's is in degrees.")
    p.add_argument("name", help="study name (data/<name>)")
    p.add_argument(RUN_DIR, dest="data", metavar="DIR", help="run directory (default: data/<name>)")
    p.add_argument("--case", action="append", help="a case id (repeatable; a robot study's "
                   "motion id or one of its joint rows)")
    p.add_argument("--query", help="pandas query on results.parquet (solved cases only)")
    p.add_argument("--best", metavar="COLUMN[:max]",
                   help="sort by a column (ascending; ':max' for descending) and take the first")
    p.add_argument("--limit", type=_positive,
                   help="cases taken by --query/--best (default: every match of --query, 1 for "
                   "--best)")
    p.add_argument("--rate", required=True, metavar="HZ",
                   help="samples a second, e.g. 1000 (times k / rate and the end)")
    p.add_argument("--format", required=True, choices=["csv", "npz", "json", "joint_trajectory"],
                   help="csv (a commented header), npz, json, or joint_trajectory (JSON of ROS "
                   "trajectory_msgs/JointTrajectory messages, radians)")
    p.add_argument("--method", default="homotopy",
                   help="homotopy (default) or a baseline the study ran: williams, toppra_path, "
                   "ruckig, ... (robot studies: williams, toppra, toppra_torque, ruckig)")
    p.add_argument("--out", metavar="FILE",
                   help="the file (default: exports/<name>/<case>-<method>-<rate>hz.<ext>)")
    p.set_defaults(func=_export)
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
