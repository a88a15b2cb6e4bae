"""Recording size and speed (issue 12): bytes per case and per sample, cases per second.

Measured in one run against the previous layout, kept here as the reference path: one entity
per case, method and derivative (float64), a static style per entity, and per case a markdown
document and a text-log line.  "as arrays" writes the same cases as a
:class:`pipeline.recording.CaseBlock` (as a runner's worker does).  "1 blueprint" writes the
viewer's blueprint (~120 KB, ~7 ms a file) into the first file only, as a runner could (the
viewer opens a run's files together).  The cases are real (the sweep of ``bench.py``: homotopy
only, 201 samples, 4 derivatives), written in chunks of 75 and 500 cases.

    python benchmarks/bench_recording.py [--cases 1000] [--sweep 4800]
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np
import rerun as rr
from bench import STUDY  # the sweep of bench.py: Figure 8 with n x a varied

from pipeline.recording import CaseBlock, write_chunk_recording
from pipeline.recording.entities import DERIVATIVES, method_color, path_part
from pipeline.recording.streams import write_rrd
from pipeline.run.cases import case_profiles
from pipeline.run.runner import chunk_size_for, run_study
from pipeline.study import parse_study


def _study(n_cases: int):
    return parse_study(tomllib.loads(STUDY.format(num_n=max(1, n_cases // 200))), "bench.toml")


def reference_write(path: Path, recording_id: str, cases) -> Path:
    """The previous layout (before issue 12), for the figures' ratios."""

    def send(rec: rr.RecordingStream) -> None:
        for case in cases:
            cid = path_part(case.case_id, "case_id")
            info = "\n".join(f"| {k} | {v!r} |" for k, v in case.info.items())
            rec.log(f"/info/{cid}", rr.TextDocument(info, media_type="text/markdown"), static=True)
            for method, (t, y) in case.profiles.items():
                time_column = rr.TimeColumn("time", duration=np.asarray(t))
                for k in range(y.shape[0]):
                    entity = f"/{DERIVATIVES[k]}/{cid}/{method}"
                    rec.log(entity, rr.SeriesLines(colors=[method_color(method)],
                                                   names=[f"{method} {case.case_id}"]), static=True)
                    rr.send_columns(entity, indexes=[time_column],
                                    columns=rr.Scalars.columns(scalars=np.asarray(y[k], float)),
                                    recording=rec)
            line = ", ".join(f"{k}={v}" for k, v in case.info.items())
            rr.send_columns(f"/info/{cid}", indexes=[rr.TimeColumn("time", duration=[0.0]),
                                                     rr.TimeColumn("iteration", sequence=[0])],
                            columns=rr.TextLog.columns(text=[f"{case.case_id}: {line}"]), recording=rec)

    return write_rrd(path, recording_id, True, send)


def _block_of(recs) -> CaseBlock:
    """The cases as one :class:`CaseBlock` (as a runner's worker has them: every case of the
    bench's sweep has its profile and its three waypoints)."""
    t = np.stack([r.profiles["homotopy"][0] for r in recs])
    # time-major, as the compiled profiles are (kernels.sampled)
    Y = np.stack([r.profiles["homotopy"][1] for r in recs], axis=2).transpose(0, 2, 1)
    t_w, q_w = (np.stack([r.waypoints[i] for r in recs]) for i in (0, 1))
    return CaseBlock([r.case_id for r in recs], {k: [r.info[k] for r in recs] for k in recs[0].info},
                     {"homotopy": (t, Y)}, (t_w, q_w))


def _writer_figures(recs, chunk: int, tmp: Path) -> dict:
    """Bytes per case and per sample, cases per second of each writer over chunks of ``chunk``."""
    samples = sum(y.size for r in recs for _, y in r.profiles.values())
    block = _block_of(recs)
    out = {}

    def one_blueprint(path, rid, cases, first):
        return write_chunk_recording(path, rid, cases, blueprint=first)

    def as_arrays(path, rid, cases, first):
        at = np.zeros(len(block), bool)
        at[[index[c.case_id] for c in cases]] = True
        return write_chunk_recording(path, rid, block.subset(at))

    index = {c: j for j, c in enumerate(block.case_ids)}
    writers = (("reference", lambda p, rid, c, first: reference_write(p, rid, c)),
               ("new", lambda p, rid, c, first: write_chunk_recording(p, rid, c)),
               ("new, as arrays", as_arrays), ("new, 1 blueprint", one_blueprint))
    for label, write in writers:
        write(tmp / "warm.rrd", "bench", recs[:chunk], True)  # streams created, imports done
        t0 = time.perf_counter()
        files = [write(tmp / f"{k:05d}.rrd", "bench", recs[k:k + chunk], k == 0)
                 for k in range(0, len(recs), chunk)]
        seconds = time.perf_counter() - t0
        size = sum(f.stat().st_size for f in files)
        out[label] = dict(kib_case=size / len(recs) / 1024, bytes_sample=size / samples,
                          cases_s=len(recs) / seconds)
    return out


def _sweep_figures(n_cases: int, tmp: Path) -> dict:
    """The whole CLI path, 2 workers: cases per second without and with recordings."""
    study = _study(n_cases)
    out = {}
    for rec in (False, True):
        t0 = time.perf_counter()
        run_study(study, tmp / f"sweep-{rec}", workers=2, recordings=rec,
                  progress_stream=open("/dev/null", "w"))
        out[rec] = study.size / (time.perf_counter() - t0)
        files = list((tmp / f"sweep-{rec}" / "recordings").glob("*.rrd"))
        if rec:
            out["kib_case"] = sum(f.stat().st_size for f in files) / study.size / 1024
    out["size"] = study.size
    return out


def run(n_cases: int = 1000, sweep: int = 4800) -> None:
    """Print the recording figures: writer alone (new vs reference, same cases, same run) and
    the sweep through the runner with and without recordings (``sweep`` cases; 0 skips it)."""
    tmp = Path(tempfile.mkdtemp(prefix="bench-recording-"))
    try:
        cases = _study(n_cases).cases().iloc[:n_cases]
        _, recs = case_profiles(cases)
        print(f"\nRecordings ({len(recs)} cases, homotopy only, 201 samples, 4 derivatives):")
        print(f"  {'cases per file':16s}{'writer':>17s}{'KiB/case':>10s}{'B/sample':>10s}"
              f"{'cases/s':>10s}")
        for chunk in (chunk_size_for(4800), 500):
            fig = _writer_figures(recs, min(chunk, len(recs)), tmp)
            for label in ("reference", "new", "new, as arrays", "new, 1 blueprint"):
                f = fig[label]
                print(f"  {chunk:<16d}{label:>17s}{f['kib_case']:10.2f}{f['bytes_sample']:10.2f}"
                      f"{f['cases_s']:10.0f}")
            ref, new = fig["reference"], fig["new"]
            print(f"  {'':16s}{'new / reference':>17s}{new['kib_case'] / ref['kib_case']:10.3f}"
                  f"{'':10s}{new['cases_s'] / ref['cases_s']:10.1f}")
        if sweep:
            s = _sweep_figures(sweep, tmp)
            cost = 1 / s[True] - 1 / s[False]
            print(f"  sweep of {s['size']} cases, 2 workers: {s[False]:.0f} cases/s without "
                  f"recordings, {s[True]:.0f} with ({s['kib_case']:.2f} KiB/case; recording "
                  f"adds {cost * 1e6:.0f} us/case of wall time)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=1000, help="cases written by each writer")
    ap.add_argument("--sweep", type=int, default=4800, help="sweep size through the runner (0: skip)")
    args = ap.parse_args()
    run(args.cases, args.sweep)


if __name__ == "__main__":
    main()
