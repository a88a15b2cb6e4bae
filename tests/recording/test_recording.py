"""Rerun recordings: real files, Rerun's own reader and CLI, a forked writer, the real viewer."""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import rerun.blueprint as rrb
from hypothesis import example, given, settings
from hypothesis import strategies as st
from rerun.chunk import RrdReader

from pipeline import recording as R
from pipeline.baselines import registry
from pipeline.recording.entities import MULTI_JOINT, method_color
from pipeline.recording.viewer import SEND_BASE

RID = "test-run-0001"


# --------------------------------------------------------------------------------------------
# Synthetic cases


def _times(rng: np.random.Generator, m: int) -> np.ndarray:
    t = np.cumsum(rng.uniform(1e-3, 2e-2, m))
    return t - t[0]  # starts at 0, strictly increasing, steps far above 1 ns


def make_case(rng: np.random.Generator, case_id: str, *, trace: bool = False) -> R.CaseRecording:
    profiles = {}
    for method in R.METHODS:
        m = int(rng.integers(40, 160))
        profiles[method] = (_times(rng, m), rng.normal(scale=100.0, size=(4, m)))
    tr = None
    if trace:
        n = 250
        zeta = rng.normal(size=n)
        zeta[:5] = np.inf
        zeta[17] = -np.inf
        residual = rng.normal(size=n) * 10.0 ** -np.arange(n, dtype=float) * 1e-3
        residual[0] = np.nan
        residual[-1] = 0.0
        tr = pd.DataFrame(
            {
                "i": np.arange(n),
                "S_v": rng.normal(size=n),
                "zeta": zeta,
                "zeta_v": rng.normal(size=n),
                "residual": residual,
            }
        )
    info = {"q0": 30.0, "via": 180.0, "final": 120.0, "t_s": float(rng.uniform(1, 4)), "n": 2}
    return R.CaseRecording(case_id, info, profiles, tr)


def three_cases(seed: int = 7) -> list[R.CaseRecording]:
    rng = np.random.default_rng(seed)
    return [
        make_case(rng, "c000", trace=True),
        make_case(rng, "n=2 a=0.5"),  # needs escaping in an entity path
        make_case(rng, "c002"),
    ]


def expected_series(cases: list[R.CaseRecording]) -> dict[tuple, tuple[str, np.ndarray, np.ndarray]]:
    """(case_id, method, quantity) -> (timeline, index, value) as the recording must hold them:
    profiles rounded to float32, traces as they are."""
    out = {}
    for case in cases:
        for method, (t, y) in case.profiles.items():
            for k, d in enumerate(R.DERIVATIVES):
                out[case.case_id, method, d] = ("time", t, y[k].astype(np.float32))
        if case.trace is not None:
            tr = case.trace
            i = tr["i"].to_numpy()
            for q in ("S_v", "zeta", "zeta_v", "residual"):
                out[case.case_id, "homotopy", q] = ("iteration", i, tr[q].to_numpy())
            with np.errstate(divide="ignore", invalid="ignore"):
                log_res = np.log10(np.abs(tr["residual"].to_numpy()))
            out[case.case_id, "homotopy", "log10_abs_residual"] = ("iteration", i, log_res)
    return out


def assert_bits_equal(got: np.ndarray, want: np.ndarray) -> None:
    """Bit-exact, in want's precision (float32 profiles: their float32 rounding exactly)."""
    finite = np.isfinite(want)
    assert np.isnan(got[~finite]).all(), "non-finite inputs must be recorded as NaN"
    got = got[finite].astype(want.dtype)
    assert np.array_equal(got.view(f"u{want.itemsize}"), want[finite].view(f"u{want.itemsize}"))


def assert_recording_holds(df: pd.DataFrame, cases: list[R.CaseRecording]) -> None:
    want = expected_series(cases)
    groups = df.groupby(["case_id", "method", "quantity"], sort=False)
    assert set(groups.groups) == set(want)
    for key, part in groups:
        timeline, index, values = want[key]
        assert set(part["timeline"]) == {timeline}
        got_index = part["index"].to_numpy()
        assert len(got_index) == len(index), key
        if timeline == "time":
            assert np.abs(got_index - index * 1e9).max() <= 1.0, key  # 1 ns
        else:
            assert np.array_equal(got_index, index)
        assert_bits_equal(part["value"].to_numpy(), values)


# --------------------------------------------------------------------------------------------
# Round trip, verify, merge


def test_roundtrip_bit_exact(tmp_path: Path) -> None:
    cases = three_cases()
    path = R.write_chunk_recording(tmp_path / "chunk-0000.rrd", RID, cases)

    assert path == tmp_path / "chunk-0000.rrd"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["chunk-0000.rrd"]  # no temporaries
    R.verify(path)
    assert R.recording_ids(path) == {(R.APP_ID, RID)}
    assert len(RrdReader(path).blueprints()) == 1

    df = R.read_recording(path)
    assert list(df.columns) == ["entity", "quantity", "method", "case_id", "timeline", "index", "value"]
    assert df["index"].dtype == np.int64 and df["value"].dtype == np.float64
    assert_recording_holds(df, cases)
    n_samples = sum(4 * t.size for c in cases for t, _ in c.profiles.values()) + 5 * 250
    assert len(df) == n_samples

    # zeta = +-inf is recorded as NaN, at the same iterations
    zeta = df[(df["case_id"] == "c000") & (df["quantity"] == "zeta")]
    assert set(zeta["entity"]) == {"/convergence/zeta/c000"}
    assert np.isnan(zeta["value"].to_numpy()[[0, 1, 2, 3, 4, 17]]).all()
    assert np.isfinite(zeta["value"].to_numpy()[5:17]).all()

    info = R.read_info(path)
    assert set(info) == {c.case_id for c in cases}
    for case in cases:
        text = info[case.case_id]
        assert text.startswith(f"{R.series_text(case.case_id, case.info)} | case {case.case_id} | ")
        assert f"t_s={case.info['t_s']!r}" in text  # full precision


def test_static_info_and_styles(tmp_path: Path) -> None:
    cases = three_cases()
    path = R.write_chunk_recording(tmp_path / "c.rrd", RID, cases)
    summary = RrdReader(path).store().summary().splitlines()
    static_lines = [line for line in summary if "static=True" in line]
    # one info entity per file, named by its first case
    assert any(line.startswith("/info/c000 ") and "TextDocument:text" in line for line in static_lines)
    entity = R.profile_entity("jerk", "ruckig", "n=2 a=0.5")
    assert entity == "/jerk/ruckig/n\\=2\\ a\\=0.5"
    assert any(line.startswith(entity + " ") and "SeriesLines:colors" in line
               and "case_id" in line for line in static_lines)
    # the one-line case list (text log) is on both timelines
    assert any(
        line.startswith("/info/c000 ") and "TextLog:text" in line and "iteration" in line for line in summary
    )


def test_two_chunks_merge_into_one_recording(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    first = [make_case(rng, "a0", trace=True), make_case(rng, "a1")]
    second = [make_case(rng, "b0"), make_case(rng, "b1", trace=True)]
    f1 = R.write_chunk_recording(tmp_path / "chunk-0000.rrd", RID, first)
    f2 = R.write_chunk_recording(tmp_path / "chunk-0001.rrd", RID, second)
    R.verify([f1, f2])

    merged = R.merge_recordings([f1, f2], tmp_path / "merged.rrd")
    R.verify(merged)
    assert [(e.application_id, e.recording_id) for e in RrdReader(merged).recordings()] == [(R.APP_ID, RID)]
    assert_recording_holds(R.read_recording(merged), first + second)
    assert set(R.read_info(merged)) == {"a0", "a1", "b0", "b1"}
    # reading the two chunk files together gives the same samples as the merged file
    pd.testing.assert_frame_equal(R.read_recording([f1, f2]), R.read_recording(merged))


def test_extract_cases(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    first = [make_case(rng, "a0", trace=True), make_case(rng, "a1")]
    second = [make_case(rng, "b0"), make_case(rng, "b1", trace=True)]
    files = [
        R.write_chunk_recording(tmp_path / "chunk-0000.rrd", RID, first),
        R.write_chunk_recording(tmp_path / "chunk-0001.rrd", RID, second),
    ]
    out = R.extract_cases(files, ["a0", "b1"], tmp_path / "subset" / "few.rrd")

    R.verify(out)
    assert R.recording_ids(out) == {(R.APP_ID, RID)}
    assert len(RrdReader(out).blueprints()) == 1
    assert set(R.read_info(out)) == {"a0", "b1"}
    assert_recording_holds(R.read_recording(out), [first[0], second[1]])
    assert sorted(p.name for p in out.parent.iterdir()) == ["few.rrd"]
    # a cut batch gets a new name: opened next to the run, no entity holds other series
    full = set(R.read_recording(files).groupby("entity")["case_id"].agg(frozenset).items())
    cut = set(R.read_recording(out).groupby("entity")["case_id"].agg(frozenset).items())
    assert all(e not in dict(full) or dict(full)[e] == ids for e, ids in cut)

    with pytest.raises(R.RecordingError, match="nope"):
        R.extract_cases(files, ["a0", "nope"], tmp_path / "bad.rrd")
    assert not (tmp_path / "bad.rrd").exists()


# --------------------------------------------------------------------------------------------
# Workers: fork, os._exit, one stream per process


def _child_write(path: str, seed: int) -> None:
    try:
        R.write_chunk_recording(path, RID, three_cases(seed))
    except BaseException:
        os._exit(1)
    os._exit(0)  # as pool workers do: no atexit, no finalizers


def test_forked_child_writes_complete_file(tmp_path: Path) -> None:
    # The parent writes first, so it holds a live cached stream when it forks: the child must
    # not use it.
    R.write_chunk_recording(tmp_path / "parent.rrd", RID, three_cases(1))
    child = tmp_path / "child.rrd"
    proc = mp.get_context("fork").Process(target=_child_write, args=(str(child), 2))
    proc.start()
    proc.join(60)
    assert proc.exitcode == 0
    R.verify([tmp_path / "parent.rrd", child])
    assert_recording_holds(R.read_recording(child), three_cases(2))
    assert_recording_holds(R.read_recording(tmp_path / "parent.rrd"), three_cases(1))


def _pool_task(args: tuple[str, int]) -> tuple[int, str]:
    path, seed = args
    R.write_chunk_recording(path, RID, three_cases(seed))
    return os.getpid(), path


def test_fork_pool_workers(tmp_path: Path) -> None:
    ctx = mp.get_context("fork")
    jobs = [(str(tmp_path / f"chunk-{k:04d}.rrd"), 100 + k) for k in range(6)]
    with cf.ProcessPoolExecutor(max_workers=2, mp_context=ctx) as pool:
        done = list(pool.map(_pool_task, jobs))
    assert {p for _, p in done} == {p for p, _ in jobs}
    files = [Path(p) for p, _ in jobs]
    R.verify(files)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(f.name for f in files)
    for path, seed in jobs:
        assert_recording_holds(R.read_recording(path), three_cases(seed))


def _os_threads() -> int:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("Threads:"):
                return int(line.split()[1])
    raise AssertionError("no Threads line")  # pragma: no cover


def test_one_stream_per_process_threads_stay_flat(tmp_path: Path) -> None:
    cases = three_cases(11)
    R.write_chunk_recording(tmp_path / "warm.rrd", RID, cases)
    before = _os_threads()
    for k in range(30):
        R.write_chunk_recording(tmp_path / f"c{k:02d}.rrd", RID, cases)
    assert _os_threads() == before  # a new stream per file would add 4 threads each
    last = tmp_path / "c29.rrd"
    R.verify([tmp_path / "c00.rrd", last])
    assert len(RrdReader(last).blueprints()) == 1  # the blueprint is in every file
    assert_recording_holds(R.read_recording(last), cases)


def test_blueprint_optional(tmp_path: Path) -> None:
    path = R.write_chunk_recording(tmp_path / "nobp.rrd", RID, three_cases(), blueprint=False)
    R.verify(path)
    assert RrdReader(path).blueprints() == []


def _robot_cases(rng: np.random.Generator, k: int = 3) -> list[R.CaseRecording]:
    """k joints of one motion: shared times per method, torques and tracking errors."""
    t = {"homotopy": _times(rng, 120), "toppra": np.repeat(_times(rng, 40), 2)}  # toppra: jumps
    cases = []
    for j in range(k):
        sig = {"torque": {m: (tt, rng.normal(scale=30.0, size=tt.size)) for m, tt in t.items()},
               "tracking_error": {"homotopy": (t["homotopy"], rng.normal(scale=1e-4, size=120))}}
        sig["torque"]["tau_max"] = (np.array([0.0, 2.0]), np.full(2, 87.0))
        cases.append(R.CaseRecording(f"m-j{j}", {"series": f"joint{j}"}, {}, None, sig))
    return cases


def test_robot_signals_round_trip_in_one_batch_per_method_and_get_the_robot_tabs(tmp_path: Path) -> None:
    cases = _robot_cases(np.random.default_rng(5))
    path = R.write_chunk_recording(tmp_path / "robot.rrd", RID, cases)
    R.verify(path)
    batches, _ = R.read_batches(path)
    assert sorted((b.quantity, b.method, len(b.case_ids)) for b in batches) == [
        ("torque", "homotopy", 3), ("torque", "tau_max", 3), ("torque", "toppra", 3),
        ("tracking_error", "homotopy", 3)]
    for b in batches:
        assert b.entity.startswith(f"/{b.quantity}/{b.method}/")
        assert b.names == [f"{b.method} joint{j}" for j in range(3)]
        for j, case in enumerate(cases):
            t, y = case.signals[b.quantity][b.method]
            assert b.index.tolist() == (t * 1e9).astype("timedelta64[ns]").astype(np.int64).tolist()
            assert b.values[:, j].tolist() == y.astype(np.float32).astype(np.float64).tolist()
    # the robot tabs only where there are signals: the plain layout stays as it was
    assert os.path.getsize(path) > os.path.getsize(
        R.write_chunk_recording(tmp_path / "plain.rrd", RID, [
            R.CaseRecording(c.case_id, c.info, c.profiles, None) for c in cases]))
    assert [c.name for c in R.default_blueprint(robot=True).root_container.contents] == [
        "profiles", "convergence", "torques", "tracking", "arm"]
    assert [c.name for c in R.default_blueprint().root_container.contents] == ["profiles", "convergence"]


def test_a_signal_must_be_a_known_quantity_with_one_row(tmp_path: Path) -> None:
    case = _robot_cases(np.random.default_rng(6), 1)[0]
    case.signals["speed"] = case.signals.pop("tracking_error")
    with pytest.raises(ValueError, match="signal 'speed' is not one of torque, tracking_error"):
        R.write_chunk_recording(tmp_path / "x.rrd", RID, [case])
    case = _robot_cases(np.random.default_rng(6), 1)[0]
    t, y = case.signals["torque"]["homotopy"]
    case.signals["torque"]["homotopy"] = (t, np.stack([y, y]))
    assert "must have shape" in R.recording_problem(case)
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------------------------
# Errors


def test_bad_input_writes_nothing(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    bad = make_case(rng, "bad")
    t, y = bad.profiles["ruckig"]
    bad.profiles["ruckig"] = (t, y[:, :-1])
    with pytest.raises(ValueError, match="ruckig"):
        R.write_chunk_recording(tmp_path / "x.rrd", RID, [make_case(rng, "ok"), bad])
    with pytest.raises(ValueError, match="duplicate"):
        R.write_chunk_recording(tmp_path / "x.rrd", RID, [make_case(rng, "d"), make_case(rng, "d")])
    assert list(tmp_path.iterdir()) == []


@settings(max_examples=25, deadline=None)
@given(scale=st.floats(1e-12, 1e300), sign=st.sampled_from([1.0, -1.0]),
       where=st.sampled_from(["time", "nan time", "inf time", "trace"]))
@example(scale=1.0, sign=-1.0, where="time")  # negative times, increasing (they were reversed)
def test_a_case_is_recordable_exactly_when_its_times_fit_in_nanoseconds(tmp_path_factory, scale,
                                                                        sign, where) -> None:
    """recording_problem says beforehand what the writer refuses: times beyond int64 ns (Rerun
    rejected the whole file, "Time columns had nulls"), non-finite times, unusable traces."""
    tmp = tmp_path_factory.mktemp("scale")
    rng = np.random.default_rng(1)
    case = make_case(rng, "c", trace=True)
    t, y = case.profiles["homotopy"]
    t, y = (t / t.max() * scale, y) if sign > 0 else (-t[::-1] / t.max() * scale, y[..., ::-1])
    if where != "time":
        t[3] = {"nan time": np.nan, "inf time": np.inf}.get(where, t[3])
    if where == "trace":
        case.trace["i"] = case.trace["i"].astype(float)
        case.trace.loc[2, "i"] = 1e300  # not an int64 iteration
    case.profiles["homotopy"] = (t, y)
    fits = where == "time" and scale <= R.MAX_TIME
    problem = R.recording_problem(case)
    assert (problem is None) == fits, problem
    path = tmp / "c.rrd"
    if fits:
        R.write_chunk_recording(path, RID, [case])
        assert_recording_holds(R.read_recording(path), [case])
    else:
        assert "'c'" in problem and "\n" not in problem
        with pytest.raises(ValueError, match="beyond|non-finite|integers"):
            R.write_chunk_recording(path, RID, [case])
        assert list(tmp.iterdir()) == []


def test_truncated_file_is_rejected(tmp_path: Path) -> None:
    path = R.write_chunk_recording(tmp_path / "c.rrd", RID, three_cases())
    data = path.read_bytes()
    broken = tmp_path / "broken.rrd"
    broken.write_bytes(data[: len(data) // 2])
    with pytest.raises(R.RecordingError, match="verify failed"):
        R.verify(broken)
    with pytest.raises(R.RecordingError):
        R.read_recording(broken)
    with pytest.raises(R.RecordingError, match="not found"):
        R.verify(tmp_path / "missing.rrd")


# --------------------------------------------------------------------------------------------
# The CLI and the viewer


def test_viewer_command(tmp_path: Path) -> None:
    cli = R.rerun_cli()
    assert Path(cli).is_file()
    out = subprocess.run([cli, "--version"], capture_output=True, text=True, check=True)
    assert "0.41" in out.stdout
    assert R.viewer_command(["a.rrd", tmp_path / "b.rrd"]) == [cli, "a.rrd", str(tmp_path / "b.rrd")]
    web = R.viewer_command("a.rrd", web=True, web_viewer_port=9091, grpc_port=9877)
    assert web == [cli, "a.rrd", "--serve-web", "--bind", "127.0.0.1"] + [
        "--web-viewer-port",
        "9091",
        "--port",
        "9877",
    ]
    assert R.web_viewer_url(9091, 9877) == (
        "http://127.0.0.1:9091/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9877%2Fproxy"
    )


def _content(chunks) -> list:
    """A store's chunks as data: entity path and columns, without the ids and times a send
    gives anew (row ids, ``log_time``), in a fixed order."""
    out = []
    for c in chunks:
        batch = c.to_record_batch()
        cols = {n: batch.column(n).to_pylist() for n in batch.schema.names
                if n not in ("rerun.controls.RowId", "log_time")}
        out.append(repr((str(c.entity_path), sorted(cols.items()))))
    return sorted(out)


def _saved_by_a_server(tmp_path: Path, send) -> Path:
    """What a real gRPC server (``rerun --serve-grpc --save``) received from ``send(proc,
    port)``, saved to a file once the server was stopped."""
    port, out = R.free_ports(1)[0], tmp_path / "received.rrd"
    proc = subprocess.Popen([R.rerun_cli(), "--serve-grpc", "--port", str(port), "--save", str(out)],
                            start_new_session=True, stderr=subprocess.DEVNULL)
    try:
        send(proc, port)
        # what the server took may still be on its way to the file: until its size stays put
        size, still, deadline = -1, 0, time.monotonic() + 60
        while still < 5 and time.monotonic() < deadline:
            time.sleep(0.2)
            now = out.stat().st_size if out.exists() else -1
            still, size = (still + 1 if now == size and now > 0 else 0), now
    finally:
        os.killpg(proc.pid, signal.SIGINT)  # the server writes the file out as it ends
        proc.wait(30)
    return out


@pytest.mark.slow  # a real server
def test_the_files_sent_to_a_viewer_are_their_recording_and_the_last_blueprint(tmp_path: Path) -> None:
    """A web viewer is sent the files (it stays idle, unlike one that loads them): what a real
    server receives is the files' recording, all of it (Rerun's own ``rrd compare`` against
    the files merged), and one blueprint, the layout given last, chunk for chunk."""
    files = [R.write_chunk_recording(tmp_path / f"c{k}.rrd", RID,
                                     [make_case(np.random.default_rng(k), f"case{k}{j}") for j in range(2)])
             for k in range(2)]
    layout = tmp_path / "arm.rbl"
    R.default_blueprint(tab="arm", robot=("j1", "j2")).save(R.APP_ID, str(layout))
    received = _saved_by_a_server(tmp_path, lambda proc, port: R.serve_files(proc, [*files, layout], port))
    merged = tmp_path / "merged.rrd"
    R.merge_recordings(files, merged)
    cli = R.rerun_cli()
    same = subprocess.run([cli, "rrd", "compare", "--unordered", str(merged), str(received)],
                          capture_output=True, text=True)
    assert same.returncode == 0, same.stderr[-3000:]
    other = R.write_chunk_recording(tmp_path / "other.rrd", RID, three_cases())
    assert subprocess.run([cli, "rrd", "compare", "--unordered", str(other), str(received)],
                          capture_output=True).returncode != 0  # the comparison can tell
    with pytest.warns(Warning, match="no footer"):  # a server's stream has no footer
        got = RrdReader(received)
    ((app, _),) = R.recording_ids(files)
    (bp,) = got.blueprints()
    assert bp.application_id == app
    sent = _content(got.stream(store=bp).to_chunks())
    given = RrdReader(layout)
    assert sent == _content(given.stream(store=given.blueprints()[0]).to_chunks())
    embedded = RrdReader(files[0])
    assert sent != _content(embedded.stream(store=embedded.blueprints()[0]).to_chunks())


@pytest.mark.slow  # a real server
def test_a_web_viewer_that_cannot_start_is_one_error_and_leaves_no_process(tmp_path: Path) -> None:
    """A port taken (the files would go to whatever listens there) or an address to bind that is
    none of this machine's is an error before anything starts; a server that exits at once (the
    same port twice) is an error once it did, and nothing is left running."""
    path = R.write_chunk_recording(tmp_path / "c.rrd", RID, three_cases())
    web, grpc = R.free_ports(2)
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        taken = holder.getsockname()[1]
        with pytest.raises(R.RecordingError, match=f"grpc_port={taken}: the port is in use"):
            R.open_viewer([path], web=True, web_viewer_port=web, grpc_port=taken)
    for bind in ("256.0.0.1", "192.0.2.1"):  # not an address; not one of this machine's
        with pytest.raises(R.RecordingError, match=f"bind='{bind}': cannot serve there"):
            R.open_viewer([path], web=True, bind=bind, web_viewer_port=web, grpc_port=grpc)
    before = {p.name for p in Path("/proc").iterdir() if p.name.isdigit()}
    with pytest.raises(R.RecordingError, match="web viewer exited .code 1. before it had the recordings"):
        R.open_viewer([path], web=True, web_viewer_port=web, grpc_port=web)  # rerun refuses one port

    def serving(p: Path) -> bool:
        try:
            return b"--serve-web" in (p / "cmdline").read_bytes()
        except OSError:  # gone meanwhile
            return False

    assert [p for p in Path("/proc").iterdir()
            if p.name.isdigit() and p.name not in before and serving(p)] == []
    with pytest.raises(R.RecordingError, match="not found"):
        R.open_viewer([tmp_path / "missing.rrd"], web=True)


_SEND_TO_A_SERVER_THAT_EXITS = """
import subprocess, sys, time
from pipeline import recording as R
(port,) = R.free_ports(1)  # nothing listens there: the SDK keeps trying to connect
server = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(1); raise SystemExit(3)"])
t0 = time.monotonic()
try:
    R.send_to_viewer([sys.argv[1]], R.grpc_url(port), server=server)
except R.RecordingError as exc:
    print(f"{time.monotonic() - t0:.3f} {exc}", flush=True)
time.sleep(600)  # killed by the test: the abandoned streams would wait 5 s each at exit
"""


def test_a_viewer_that_exits_while_it_is_sent_the_files_ends_the_send_at_its_exit(tmp_path):
    """The send watches the server it was given: one that exits after its gRPC port listened
    (rerun exits so on a web port it cannot take, a race the test above can meet) is an error
    at its exit, not after the SDK's connection attempts (5 s each) and the send's budget.  In a
    process of its own, killed once it answered: its abandoned streams try to connect for tens
    of seconds, to a port a later test could be given."""
    path = R.write_chunk_recording(tmp_path / "c.rrd", RID, three_cases())
    proc = subprocess.Popen([sys.executable, "-c", _SEND_TO_A_SERVER_THAT_EXITS, str(path)],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        line = proc.stdout.readline()
    finally:
        proc.kill()
        proc.wait()
    seconds, _, message = line.strip().partition(" ")
    assert message == "the web viewer exited (code 3) before it had the recordings", line
    assert 1 <= float(seconds) < 0.5 * SEND_BASE, line  # its exit ended the send, no timeout


def test_failed_merge_leaves_nothing(tmp_path: Path) -> None:
    path = R.write_chunk_recording(tmp_path / "c.rrd", RID, three_cases())
    broken = tmp_path / "broken.rrd"
    broken.write_bytes(b"not a recording")
    with pytest.raises(R.RecordingError, match="merge failed"):
        R.merge_recordings([path, broken], tmp_path / "merged.rrd")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.rrd", "c.rrd"]


def test_method_colors_come_from_the_registry() -> None:
    assert R.METHODS == tuple(m.name for m in registry.METHODS.values() if m.profile)
    assert all(method_color(m) == registry.color(m) for m in R.METHODS)
    assert all(R.series_color(m, 0.0) == registry.color(m) for m in R.METHODS)  # shade 0


def test_no_two_methods_drawn_together_share_a_shade() -> None:
    """Every shade of a method is more than 20 per channel from every shade of another drawn
    in the same views, so the viewer's legends and the screenshots' colour tables (within 10
    per channel) tell them apart: the registry's methods and a robot motion's (toppra's
    multi-joint retiming is in a joint's profiles next to its 1-DOF toppra_path) with the
    waypoints; the torque limits (dark grey) with the trajectories of the torque views."""
    s = np.linspace(*R.SHADE_RANGE, 13)

    def gap(a: str, b: str) -> float:
        A, B = (np.array([R.shade(method_color(m), x) for x in s], float) for m in (a, b))
        return float(np.abs(A[:, None] - B[None]).max(-1).min())

    together = [*R.METHODS, *(m for m in R.ROBOT_COLORS if m not in R.LIMIT_METHODS), R.WAYPOINTS]
    torque_views = ["homotopy", "williams", *MULTI_JOINT]
    pairs = [(a, b) for i, a in enumerate(together) for b in together[i + 1:]]
    pairs += [(R.LIMIT_METHODS[0], m) for m in torque_views]
    gaps = {(a, b): gap(a, b) for a, b in pairs}
    assert min(gaps.values()) > 20, sorted(gaps.items(), key=lambda kv: kv[1])[:3]


def test_every_method_of_a_case_gets_its_shade_and_traces_share_a_padded_batch(tmp_path: Path) -> None:
    rng = np.random.default_rng(9)
    cases = [make_case(rng, f"c{k}", trace=True) for k in range(4)]
    cases[2].trace = cases[2].trace.iloc[:200]  # shorter: the same batch, NaN after its end
    path = R.write_chunk_recording(tmp_path / "c.rrd", RID, cases)
    assert_recording_holds(R.read_recording(path), cases)
    batches, _ = R.read_batches(path)
    traces = [b for b in batches if b.kind == "trace"]
    assert len(traces) == len(R.TRACE_QUANTITIES)  # one batch per quantity for the 4 traces
    assert traces[0].values.shape == (250, 4) and traces[0].count.tolist() == [250, 250, 200, 250]
    assert np.isnan(traces[0].values[200:, 2]).all()
    shades = R.case_shades(4, "c0")
    for b in batches:
        for j, cid in enumerate(b.case_ids):
            k = int(cid[1:])
            assert tuple(b.colors[j]) == R.series_color(b.method, shades[k])
            assert b.names[j] == f"{b.method} {cid}"  # no series, no label: the case id


def test_a_trace_must_count_its_iterations_one_by_one(tmp_path: Path) -> None:
    case = make_case(np.random.default_rng(2), "c", trace=True)
    case.trace = case.trace.iloc[::2]
    assert "consecutive" in R.recording_problem(case)
    with pytest.raises(ValueError, match="consecutive"):
        R.write_chunk_recording(tmp_path / "x.rrd", RID, [case])


# --------------------------------------------------------------------------------------------
# Cases as arrays (CaseBlock): the same recording as its cases one by one


@st.composite
def case_blocks(draw):
    """A block of 1-10 cases: 1-2 methods of 1-4 derivatives on 1-6 samples, times shared by
    some cases (one batch) or their own, some profiles with non-finite samples (not recorded),
    some cases unrecordable (a time beyond what Rerun holds, a NaN time, a control character
    in the id), waypoints with unknown (NaN) positions."""
    N, M = draw(st.integers(1, 10)), draw(st.integers(1, 6))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    ids = [f"c{j:03d}" + ("\x07" if draw(st.integers(0, 15)) == 0 else "") for j in range(N)]
    bases = np.cumsum(rng.uniform(1e-3, 1.0, (3, M)), axis=1)
    profiles = {}
    for method in R.METHODS[:draw(st.integers(1, 2))]:
        t = bases[rng.integers(0, 3, N)].copy()  # three sets of times, shared
        bad = rng.integers(0, 12, N)
        t[bad == 0, -1] = 1e10  # beyond MAX_TIME
        t[bad == 1, 0] = np.nan
        Y = rng.normal(scale=100.0, size=(draw(st.integers(1, 4)), N, M))
        Y[:, bad == 2, 0] = np.inf  # not recorded (an infeasible case)
        Y[0, bad == 3, 0] = 1e300  # beyond float32: kept in float64
        if draw(st.booleans()):  # time-major, as the compiled profiles are
            Y = np.ascontiguousarray(Y.transpose(0, 2, 1)).transpose(0, 2, 1)
        profiles[method] = (t, Y)
    t_w = np.concatenate([np.zeros((N, 1)), rng.uniform(0.5, 1.0, (N, 1)), np.full((N, 1), 2.0)],
                         axis=1)
    q_w = rng.normal(size=(N, 3))
    q_w[rng.integers(0, 3, N) == 0, 1] = np.nan  # point to point: no via point
    t_w[np.isnan(q_w)] = np.nan
    info = {"series": [f"n={j}" if j % 3 else "" for j in range(N)],
            "label": ["", *["x"] * (N - 1)], "n": rng.normal(size=N).tolist(),
            "status": ["exact"] * N}
    return R.CaseBlock(ids, info, profiles, (t_w, q_w) if draw(st.booleans()) else None)


def _same_batch(a, b) -> bool:
    for f in a.__dataclass_fields__:
        x, y = getattr(a, f), getattr(b, f)
        if isinstance(x, np.ndarray):
            if not (x.shape == y.shape and x.dtype == y.dtype and np.array_equal(x, y, equal_nan=True)):
                return False
        elif x != y:
            return False
    return True


@settings(max_examples=150, deadline=None)
@given(case_blocks())
def test_a_block_is_checked_and_batched_as_its_cases_one_by_one(block):
    from pipeline.recording.batches import block_batches, info_batch, profile_batches, waypoint_batches

    kept, checked, problems = R.recordable_cases(block)
    cases, checked_cases, problems_cases = R.recordable_cases(block.cases())
    assert problems == problems_cases
    assert kept.case_ids == [c.case_id for c in cases]
    if not cases:
        return
    want = (profile_batches(cases, [p for p, _, _, _ in checked_cases])
            + waypoint_batches(cases, [w for _, _, _, w in checked_cases]))
    got = block_batches(kept)
    assert len(got) == len(want) and all(map(_same_batch, got, want))
    assert _same_batch(info_batch(kept), info_batch(cases))


def test_a_block_writes_the_file_its_cases_write(tmp_path):
    rng = np.random.default_rng(5)
    N, M = 40, 201
    t = np.tile(np.linspace(0.0, 3.0, M), (N, 1))
    t[N // 2:] *= 1.5  # two batches
    Y = rng.normal(scale=50.0, size=(4, N, M))
    Y[:, 3] = np.nan  # an infeasible case: no profile
    q_w = rng.normal(size=(N, 3))
    q_w[:5, 1] = np.nan
    block = R.CaseBlock([f"case-{j:02d}" for j in range(N)],
                        {"n": rng.normal(size=N).tolist(), "series": [f"n={j}" for j in range(N)]},
                        {"homotopy": (t, Y)}, (np.array([[0.0, 1.5, 3.0]] * N), q_w))
    a = R.write_chunk_recording(tmp_path / "block.rrd", RID, block)
    b = R.write_chunk_recording(tmp_path / "cases.rrd", RID, block.cases())
    (ba, ia), (bb, ib) = R.read_batches(a), R.read_batches(b)
    assert len(ba) == len(bb) == 10 and all(map(_same_batch, ba, bb))  # 2 x 4 profiles, 2 waypoints
    assert R.read_info(a) == R.read_info(b)
    assert ia[0].document == ib[0].document
    with pytest.raises(ValueError, match="duplicate case_id"):
        R.write_chunk_recording(tmp_path / "dup.rrd", RID, R.CaseBlock(["x", "x"]))
    with pytest.raises(ValueError, match="beyond what a recording holds"):
        t[0, -1] = 1e10
        R.write_chunk_recording(tmp_path / "far.rrd", RID, block)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["block.rrd", "cases.rrd"]


def _views(container) -> list:
    """Every view of a blueprint container, depth first."""
    out = []
    for sub in container.contents:
        out += _views(sub) if isinstance(sub, rrb.Container) else [sub]
    return out


def test_a_robot_joints_signals_get_a_view_each_and_the_motions_names_say_multi_joint(
        tmp_path: Path) -> None:
    cases = _robot_cases(np.random.default_rng(7))
    for j, case in enumerate(cases):
        case.joint = f"panda_joint{j + 1}"
        case.signals["torque"]["ruckig"] = case.signals["torque"]["homotopy"]
        case.profiles = {"ruckig": (np.linspace(0, 1, 5), np.ones((4, 5))),
                         "toppra": (np.linspace(0, 2, 5), np.ones((4, 5)))}
    path = R.write_chunk_recording(tmp_path / "robot.rrd", RID, cases)
    R.verify(path)
    batches, _ = R.read_batches(path)
    signals = [b for b in batches if b.quantity in R.SIGNALS]
    # one entity per joint and method, a series each, under /<quantity>/<joint>/<method>
    assert sorted((b.quantity, b.joint, b.method) for b in signals) == sorted(
        (q, f"panda_joint{j + 1}", m) for j in range(3)
        for q, m in [("torque", "homotopy"), ("torque", "tau_max"), ("torque", "toppra"),
                     ("torque", "ruckig"), ("tracking_error", "homotopy")])
    for b in signals:
        assert b.entity.startswith(f"/{b.quantity}/{b.joint}/{b.method}/") and len(b.names) == 1
        title = {"toppra": "toppra (multi-joint)", "ruckig": "ruckig (multi-joint)"}.get(
            b.method, b.method)
        assert b.names == [f"{title} joint{b.case_ids[0][-1]}"]  # case m-j<j>: series joint<j>
    # in the profiles: the joint's own ruckig is 1-DOF, toppra the motion's
    names = {n for b in batches if b.quantity == "position" for n in b.names}
    assert names == {f"{m} joint{j}" for j in range(3)
                     for m in ("ruckig (1-DOF)", "toppra (multi-joint)")}
    # the embedded blueprint: a view per joint in each robot tab, units in the names, and no
    # legend but in the tabs' keys
    bp = R.default_blueprint(robot=tuple(f"panda_joint{j + 1}" for j in range(3)))
    tabs = {t.name: _views(t) for t in bp.root_container.contents if isinstance(t, rrb.Container)}
    (arm,) = [t for t in bp.root_container.contents if t.name == "arm"]
    assert isinstance(arm, rrb.Spatial3DView) and arm.origin == "/arm"
    assert [v.name for v in tabs["torques"] if isinstance(v, rrb.TimeSeriesView)] == [
        *(f"panda_joint{j + 1} (N m): torque tau, ±tau_max" for j in range(3)),
        "key: panda_joint1 (N m)"]
    assert [v.name for v in tabs["torques"] if isinstance(v, rrb.TextDocumentView)] == [
        "cases, every column (torques)"]  # the info table: every case's whole row
    assert [v.origin for v in tabs["tracking"]][:3] == [
        f"/tracking_error/panda_joint{j + 1}" for j in range(3)]
    assert [v.name for v in tabs["profiles"]][:4] == [
        "position (rad)", "velocity (rad/s)", "acceleration (rad/s^2)", "jerk (rad/s^3)"]
    for tab in tabs.values():
        shown = [v.name for v in tab if isinstance(v, rrb.TimeSeriesView)
                 and v.properties["PlotLegend"].visible.as_arrow_array().to_pylist() == [True]]
        assert len(shown) == 1 and shown[0].startswith("key: "), shown
    assert len(RrdReader(path).blueprints()) == 1
    # a file of 1-DOF cases keeps its names and units-free views
    assert [v.name for v in _views(R.default_blueprint().root_container)][:4] == list(R.DERIVATIVES)
