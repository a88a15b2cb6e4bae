"""The viewer's default layout, embedded in every file: two tabs, one per timeline (and two more,
torques and tracking errors, a view per joint, in a robot study's files); legends in views of
their own."""

from __future__ import annotations

import uuid

import rerun as rr
import rerun.blueprint as rrb

from .arm import ARM
from .entities import DERIVATIVES, SIGNAL_UNITS, TRACE_QUANTITIES

__all__ = ["default_blueprint"]

_BLUEPRINT_NAMESPACE = uuid.UUID("8f0c7c1e-93c5-4f5e-9d6a-4b7f0d2a6e11")

_TRACE_TITLES = {
    "S_v": "S_v",
    "zeta": "zeta",
    "zeta_v": "zeta_v",
    "residual": "residual",
    "log10_abs_residual": "log10 |residual|",
}


def _fix_ids(container: rrb.Container, prefix: str = "root") -> None:
    """Give containers and views deterministic ids, so that every file has the same layout."""
    container.id = uuid.uuid5(_BLUEPRINT_NAMESPACE, prefix)
    for k, sub in enumerate(container.contents):
        name = f"{prefix}/{k}"
        if isinstance(sub, rrb.Container):
            _fix_ids(sub, name)
        else:
            sub.id = uuid.uuid5(_BLUEPRINT_NAMESPACE, name)


#: The robot tabs: signal, tab name, view title.
_ROBOT_TABS = (("torque", "torques", "torque tau, ±tau_max"),
               ("tracking_error", "tracking", "tracking error q_ref - q"))

#: The robot's 3D tab (:mod:`.arm`): every trajectory's arm (lines and meshes), end-effector
#: path, the via poses.
ARM_TAB = "arm"

#: The arm tab's camera (metres, z up): an arm of about a metre's reach seen whole, from the
#: front right and above, its base at the origin.
_EYE, _LOOK_AT = (1.2, -1.2, 0.9), (0.25, 0.0, 0.35)

#: A robot study's units of the profiles (its joints' positions are radians).
_ROBOT_UNITS = {"position": "rad", "velocity": "rad/s", "acceleration": "rad/s^2",
                "jerk": "rad/s^3"}


def _key(origin: str, name: str) -> rrb.TimeSeriesView:
    """The tab's legend-bearing view (``key: ...``): the legend of the series under ``origin``
    (every method's colour) in a view of its own, so that no legend covers another plot."""
    return rrb.TimeSeriesView(origin=origin, contents="$origin/**", name=f"key: {name}",
                              plot_legend=rrb.PlotLegend(corner="LeftTop", visible=True))


def _plot(origin: str, name: str) -> rrb.TimeSeriesView:
    """A time-series view of the series under ``origin``, without a legend (the tab's key has
    it)."""
    return rrb.TimeSeriesView(origin=origin, contents="$origin/**", name=name,
                              plot_legend=rrb.PlotLegend(visible=False))


def _robot_tab(signal: str, name: str, title: str, joints: tuple[str, ...]) -> rrb.Container:
    """A robot tab: a grid of one view per joint (``/<signal>/<joint>``; one view of
    ``/<signal>`` without joints) and the tab's key in its last cell, the case list beside."""
    unit = SIGNAL_UNITS[signal]
    origins = [f"/{signal}/{rr.escape_entity_path_part(j)}" for j in joints] or [f"/{signal}"]
    # the unit first: a narrow view's title is cut at its end
    views = [_plot(o, f"{j} ({unit}): {title}") for o, j in zip(origins, joints or (signal,),
                                                                strict=True)]
    views.append(_key(origins[0], f"{joints[0] if joints else signal} ({unit})"))
    return rrb.Horizontal(
        rrb.Grid(*views, grid_columns=4 if len(views) > 4 else 2),
        rrb.Vertical(
            rrb.TextLogView(origin="/info", contents="$origin/**", name=f"cases ({name})"),
            # the whole rows (a log line is cut at the column's width): the file's info table
            rrb.TextDocumentView(origin="/info", contents="$origin/**",
                                 name=f"cases, every column ({name})"),
            row_shares=[1, 2]),
        column_shares=[4, 1],
        name=name,
    )


def default_blueprint(tab: str = "profiles", *, robot: bool | tuple[str, ...] = False
                      ) -> rrb.Blueprint:
    """The default layout: two tabs, one per timeline.

    Tab "profiles" (timeline ``time``): a 2×2 grid of time-series views, one per derivative
    (``/position/**``, ``/velocity/**``, ``/acceleration/**``, ``/jerk/**``: all cases, all
    methods; a series per case named ``<method> <series>``, in a shade of its method's
    colour; in the position view each case's waypoints as points, ``waypoints <series>``), and
    beside them the key (a view of ``/position`` with the legend) above a text-log view of the
    cases (one line per case, its series first).
    Tab "convergence" (timeline ``iteration``): one view per trace quantity (``S_v``, ``zeta``,
    ``zeta_v``, ``residual``, ``log10 |residual|``), the key (of ``S_v``) in the grid's last
    cell, and the same case list.

    No view but a key shows a legend: Rerun draws a legend over its plot, so each tab's legend
    has a view of its own.  All time-series views plot along the one active timeline of the
    time panel, and profiles and traces live on different timelines, so they are on separate
    tabs, and the convergence views' titles say which timeline to select.  The full info of a
    file's cases is the markdown table at ``/info/<batch>`` (select it to read it): a
    text-document view shows one document only, so the list uses the one-line text logs.

    With ``robot`` (a robot study's files), the profile views' names carry the units (rad,
    rad/s, ...); each joint's profiles and waypoints are under its joint
    (``/position/<joint>/<method>/<batch>``), and the profiles tab keeps its 2×2 grid of the
    derivatives, every joint's series in each view, with joint 1's key (a view of
    ``/position/<joint 1>``: each of its methods and its waypoints once, as the torques tab's
    key is joint 1's; Rerun 0.41's legend shows at most 13 entries, fewer than the 7 joints of 3
    methods a key of ``/position`` had); and two more tabs on timeline ``time``: "torques"
    (``/torque/<joint>/**``, a view per joint: a series per method named ``<method> <joint>``,
    the multi-joint motions' ``toppra (multi-joint)``, and the joint's limits ``tau_max``,
    ``-tau_max`` as constant lines) and "tracking" (``/tracking_error/<joint>/**``), each a grid
    of the joints' views with the key in its last cell, next to the case list and the file's
    info table (its rows whole: a log line is cut at the column's width); and "arm"
    (``/arm/**``, a 3D view): every trajectory's arm as lines in its method's colour inside the
    robot's collision meshes tinted in that colour, translucent (lines alone for a robot without
    meshes), all moving together on the time panel (one is hidden by its entity in the view's
    tree), their end-effector paths and the via poses. Other files keep the two tabs.

    Parameters
    ----------
    tab : {"profiles", "convergence", "torques", "tracking", "arm"}, optional
        The tab shown first, and the time panel's timeline accordingly (the last three with
        ``robot`` only).
    robot : bool or tuple of str, optional
        Add the robot tabs: a view per joint of the tuple (the joints' names), one view of
        all the signals with True.

    Returns
    -------
    rerun.blueprint.Blueprint
    """
    tabs = ["profiles", "convergence", *((*(name for _, name, _ in _ROBOT_TABS), ARM_TAB)
                                         if robot else ())]
    if tab not in tabs:
        raise ValueError(f"tab must be one of {', '.join(map(repr, tabs))}, got {tab!r}")
    joints = robot if isinstance(robot, tuple) else ()
    units = {d: f" ({_ROBOT_UNITS[d]})" if robot else "" for d in DERIVATIVES}
    profiles = [_plot(f"/{d}", f"{d}{units[d]}") for d in DERIVATIVES]
    # a robot's key: joint 1's profiles (Rerun 0.41's legend shows at most 13 entries)
    key_origin = f"/position/{rr.escape_entity_path_part(joints[0])}" if joints else "/position"
    key_name = f"{joints[0]} position" if joints else "position"
    key_name += units["position"]
    convergence = [_plot(f"/convergence/{q}", f"{_TRACE_TITLES[q]} (timeline: iteration)")
                   for q in TRACE_QUANTITIES]
    convergence.append(_key(f"/convergence/{TRACE_QUANTITIES[0]}", "S_v (timeline: iteration)"))
    robot_tabs = [_robot_tab(signal, name, title, joints)
                  for signal, name, title in _ROBOT_TABS if robot]
    if robot:  # every method's arm in one view, each in its colour, moving on the time panel
        robot_tabs.append(rrb.Spatial3DView(
            origin=f"/{ARM}", contents="$origin/**", name=ARM_TAB,
            eye_controls=rrb.EyeControls3D(position=_EYE, look_target=_LOOK_AT, eye_up=(0, 0, 1))))
    root = rrb.Tabs(
        rrb.Horizontal(
            rrb.Grid(*profiles, grid_columns=2),
            rrb.Vertical(_key(key_origin, key_name),
                         rrb.TextLogView(origin="/info", contents="$origin/**", name="cases"),
                         row_shares=[1, 1]),
            column_shares=[3, 1],
            name="profiles",
        ),
        rrb.Horizontal(
            rrb.Grid(*convergence, grid_columns=2),
            rrb.TextLogView(origin="/info", contents="$origin/**", name="cases (iteration)"),
            column_shares=[3, 1],
            name="convergence",
        ),
        *robot_tabs,
        active_tab=tabs.index(tab),
        name="iostv-hf",
    )
    _fix_ids(root)
    return rrb.Blueprint(
        root,
        rrb.TimePanel(timeline="iteration" if tab == "convergence" else "time", state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        auto_layout=False,
        auto_views=False,
    )
