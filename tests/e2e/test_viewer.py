"""The real Rerun web viewer in headless Chromium, on what users open in it: a study's
recordings, every method's series in the blueprint's first tab, a sweep's legend, and a Panda
run's arm, torques and profiles tabs.

One viewer and one page for all of them (:func:`tests.support.browser.viewer_screenshots`):
under software WebGL a page costs ~15 s and ~30 CPU-seconds to load, a recording sent to it
8-13 s and 15-23.  The recordings go to it in an order where each stage's check fails on what
the stage before showed (a study's homotopy and Williams, then every method, then nine shades
of the homotopy, then the Panda's arms), so a stage passes on its own recording alone."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline import recording as R
from pipeline.robot.robots import load_robot
from tests.robot.test_dynamics import STUDY
from tests.support import browser, runs

pytestmark = pytest.mark.slow
PANDA = load_robot("panda")
#: The recording id of the file of every method's series.
RID = "test-run-0001"


# ---------------------------------------------------------------- what is shown

def _smooth_cases() -> list[R.CaseRecording]:
    cases = []
    for c, duration in enumerate((2.0, 2.6)):
        profiles = {}
        for k, method in enumerate(R.METHODS):
            t = np.linspace(0.0, duration * (1 + 0.08 * k), 300)
            s = t / t[-1]
            p = 30 + 150 * (10 * s**3 - 15 * s**4 + 6 * s**5)
            v = np.gradient(p, t)
            a = np.gradient(v, t)
            profiles[method] = (t, np.vstack([p, v, a, np.gradient(a, t)]))
        cases.append(R.CaseRecording(f"case{c}", {"q0": 30.0, "t_s": duration}, profiles))
    return cases


def series_pixels(png: Path, files) -> dict[str, int]:
    """Pixels of each method's series colours (every shade recorded) in a screenshot."""
    from PIL import Image

    rgb = np.asarray(Image.open(png).convert("RGB")).astype(np.int16)
    counts: dict[str, int] = {}
    for b in R.read_batches(files)[0]:
        if b.quantity == "position":
            for color in b.colors:
                hit = int((np.abs(rgb - color.astype(np.int16)).max(axis=2) <= 10).sum())
                counts[b.method] = counts.get(b.method, 0) + hit
    return counts


#: The viewer's content between its tab bar and its time panel (pixels of the 1600 x 1000 page).
_CONTENT = (60, 975)


def _joint_cells(png):
    """The torques tab's grid as drawn: its columns (the bands of coloured pixels, any series,
    wider than 200 px: the plots side by side) and, in each cell (a column x a half of the
    content: the blueprint's 4 x 2 grid), the coloured pixels and the homotopy's and Williams'."""
    from PIL import Image

    rgb = np.asarray(Image.open(png).convert("RGB")).astype(int)
    colored = rgb.max(axis=2) - rgb.min(axis=2) > 60  # the series (axes and text are grey)
    top, bottom = _CONTENT
    colored[:top], colored[bottom:] = False, False
    cols = [b for b in browser.bands(colored, 1, gap=15) if b[1] - b[0] > 200]
    masks = {"colored": colored, **{m: browser.method_mask(png, m) for m in ("homotopy", "williams")}}
    mid = (top + bottom) // 2
    cells = {(i, j): {k: int(m[r0:r1, c0:c1].sum()) for k, m in masks.items()}
             for i, (c0, c1) in enumerate(cols) for j, (r0, r1) in enumerate(((top, mid), (mid, bottom)))}
    return cols, cells


def _grid_of_joints(png):
    """A screenshot check: a series drawn in every cell of a 4 x 2 grid of plots (the Panda's 7
    joints and the key), the homotopy and Williams in most of them."""
    cols, cells = _joint_cells(png)
    both = sum(1 for c in cells.values() if min(c["homotopy"], c["williams"]) >= 20)
    passed = len(cols) == 4 and all(c["colored"] >= 300 for c in cells.values()) and both >= 6
    return passed, (cols, cells)


def _line_colors(batches, quantity) -> dict[str, dict[str, tuple[int, int, int]]]:
    """Per joint, its series' colours of ``quantity`` by method (lines only: the waypoints'
    markers in the plots are dots too)."""
    out: dict = {}
    for b in batches:
        if b.quantity == quantity and b.kind == "profile":
            for c in b.colors:
                out.setdefault(b.joint, {})[b.method] = tuple(int(v) for v in c)
    return out


def _key_of_joint_one(batches, joints):
    """A screenshot check of the profiles tab: each of joint 1's position colours a legend dot
    exactly once; no other joint's colour one, nor a colour of joint 1's torques key alone
    (its multi-joint ruckig, Williams, toppra_torque: the torques tab is not shown)."""
    position, torque = _line_colors(batches, "position"), _line_colors(batches, "torque")
    mine = list(position[joints[0]].values())
    others = [c for j in joints[1:] for c in position[j].values()]
    torques_only = [c for m, c in torque[joints[0]].items()
                    if m not in position[joints[0]] and m not in R.LIMIT_METHODS]

    def check(png):
        dots = [browser.legend_dots(png, colors) for colors in (mine, others, torques_only)]
        passed = all(len(d) == 1 for d in dots[0]) and not any(dots[1]) and not any(dots[2])
        return passed, dots
    return check


@pytest.fixture(scope="module")
def viewer_shots(tmp_path_factory):
    """Every stage's screenshot check, in one browser: the example study's recordings (the page
    opened on them), a file of every method's series, the series sweep, then the Panda run on
    its arm tab (a layout file of the same blueprint), its torques tab and its profiles tab
    (blueprints sent to the running viewer)."""
    tmp = tmp_path_factory.mktemp("viewer")
    example = sorted((runs.example_run(tmp / "example") / "recordings").glob("chunk-*.rrd"))
    smooth = R.write_chunk_recording(tmp / "view.rrd", RID, _smooth_cases())
    (tmp / "sweep").mkdir()
    sweep = sorted((runs.series_sweep(tmp / "sweep") / "recordings").glob("chunk-*.rrd"))
    sweep_colors = [tuple(int(v) for v in c) for b in R.read_batches(sweep)[0]
                    if b.quantity == "position" and b.method == "homotopy" for c in b.colors]
    (tmp / "panda").mkdir()
    panda = sorted((runs.panda_run(tmp / "panda", STUDY) / "recordings").glob("*.rrd"))
    joints = tuple(PANDA.joint_names)
    layout = tmp / "arm.rbl"
    R.default_blueprint(tab="arm", robot=joints).save(R.APP_ID, str(layout))
    batches, _ = R.read_batches(panda)
    out = browser.screenshot_dir(tmp)
    names = ("study_web_viewer", "recording_web_viewer", "recording_sweep_legend",
             "recording_arm", "recording_torques", "recording_profiles")
    shots = {name: out / f"{name}.png" for name in names}

    def legend(png):  # one legend entry per series, no shade twice
        dots = browser.legend_dots(png, sweep_colors)
        return all(len(d) == 1 for d in dots), dots

    values = browser.viewer_screenshots(example, [
        (None, shots["study_web_viewer"], browser.drawn(["homotopy", "williams"])),
        ([smooth], shots["recording_web_viewer"], browser.drawn(R.METHODS)),
        (sweep, shots["recording_sweep_legend"], legend),
        ([*panda, layout], shots["recording_arm"], browser.drawn(["williams"])),
        (R.default_blueprint(tab="torques", robot=joints), shots["recording_torques"],
         _grid_of_joints),
        (R.default_blueprint(tab="profiles", robot=joints), shots["recording_profiles"],
         _key_of_joint_one(batches, joints)),
    ], budget=150)  # a stage: ~6-30 s alone; up to ~140 s seen on a loaded machine
    study, _, dots, arm, torques, profiles = values
    return {"study": study, "smooth": (shots["recording_web_viewer"], smooth), "legend": dots,
            "arm": arm, "torques": torques, "profiles": profiles, "shots": shots}


def test_web_viewer_shows_a_study_recording(viewer_shots):
    """The example study's recordings (as the CLI wrote them, in chunks)."""
    counts = viewer_shots["study"]
    assert min(counts["homotopy"], counts["williams"]) >= 500, counts


def test_web_viewer_renders_the_blueprint(viewer_shots):
    """Every method's series plotted in the blueprint's first tab, in its recorded colours."""
    shot, path = viewer_shots["smooth"]
    counts = series_pixels(shot, [path])
    assert set(counts) == set(R.METHODS) and min(counts.values()) >= 500, counts


def test_web_viewer_shows_a_legend_of_the_sweep(viewer_shots):
    """The position view's legend lists the 9 series, one row each, in the order of the sweep,
    each row's dot in its series' own shade."""
    dots = viewer_shots["legend"]
    assert len(dots) == runs.SWEEP_CASES and all(len(d) == 1 for d in dots), dots
    ys = np.array([d[0][0] for d in dots])
    xs = np.array([d[0][1] for d in dots])
    assert np.ptp(xs) <= 2, xs  # one column
    assert (np.diff(ys) >= 15).all(), ys  # in the sweep's order, a text line apart


def test_the_web_viewer_shows_joint_ones_profiles_in_the_key(viewer_shots):
    """The profiles tab's legend: each of joint 1's series once (a dot in its own shade), no
    other joint's (before, the key listed 7 joints x 3 methods and the legend cut it at 13)."""
    mine, theirs, torques = viewer_shots["profiles"]
    assert len(mine) == 2 and all(len(d) == 1 for d in mine), mine  # homotopy, toppra
    assert not any(theirs), theirs
    assert len(torques) == 3 and not any(torques), torques  # the torques tab's key not shown


def test_the_web_viewer_draws_the_arm_in_its_3d_tab(viewer_shots):
    """At the time cursor (the end) the arms stand at the final pose, Williams' drawn over the
    others, with the end-effector paths; no colour of a method without an arm."""
    counts = viewer_shots["arm"]
    assert counts["williams"] >= 500, counts  # its arm's links, drawn last
    assert counts["homotopy"] + counts["ruckig"] >= 100, counts  # their end-effector paths
    # the control: a method that has no arm, its colour no blend of two drawn (antialiased
    # edges of green and blue lines are cyan, least_velocity's: 73 pixels)
    assert counts["ruckig_velocity"] < 50, counts
    # nor a grid of per-joint plots: the arm tab is one 3D view
    assert not _grid_of_joints(viewer_shots["shots"]["recording_arm"])[0]


def test_the_web_viewer_draws_each_joints_torques_in_a_plot_of_its_own(viewer_shots):
    """The torques tab: a grid of 4 x 2 plots (7 joints and the key), each with its series; the
    plots side by side, none covering another (bands of coloured pixels apart)."""
    cols, cells = viewer_shots["torques"]
    assert len(cols) == 4, cols
    assert all(c["colored"] >= 300 for c in cells.values()), cells  # a series in every plot
    # the homotopy and Williams in most (joint 7's torques lie on the zero line, under ruckig's)
    assert sum(1 for c in cells.values() if min(c["homotopy"], c["williams"]) >= 20) >= 6, cells
    width = 1600 / (len(cols) + 1)  # a plot about a fifth of the page: the case list beside them
    assert all(0.5 * width < c1 - c0 < width for c0, c1 in cols), cols
