"""The viewer's default layout, embedded in every file: two tabs, one per timeline (and two more,
torques and tracking errors, in a robot study's files)."""

from __future__ import annotations

import uuid

import rerun.blueprint as rrb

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
_ROBOT_TABS = (("torque", "torques", "joint torque tau_i, limits ±tau_max"),
               ("tracking_error", "tracking", "tracking error e_i = q_ref,i - q_i"))


def default_blueprint(tab: str = "profiles", *, robot: bool = False) -> rrb.Blueprint:
    """The default layout: two tabs, one per timeline.

    Tab "profiles" (timeline ``time``): a 2×2 grid of time-series views, one per derivative
    (``/position/**``, ``/velocity/**``, ``/acceleration/**``, ``/jerk/**``: all cases, all
    methods; a series per case named ``<method> <series>``, in a shade of its method's
    colour; in the position view each case's waypoints as points, ``waypoints <series>``), and a
    text-log view of the cases (one line per case, its series first).
    Tab "convergence" (timeline ``iteration``): one view per trace quantity (``S_v``, ``zeta``,
    ``zeta_v``, ``residual``, ``log10 |residual|``) and the same case list.

    All time-series views plot along the one active timeline of the time panel, and profiles
    and traces live on different timelines, so they are on separate tabs, and the convergence
    views' titles say which timeline to select.  The full info of a file's cases is the
    markdown table at ``/info/<batch>`` (select it to read it): a text-document view shows one
    document only, so the list uses the one-line text logs.

    With ``robot`` (a robot study's files), two more tabs on timeline ``time``: "torques"
    (``/torque/**``: a series per method and joint named ``<method> <joint>``, and each joint's
    limits ``tau_max``, ``-tau_max`` as constant lines) and "tracking" (``/tracking_error/**``),
    each one view with its legend next to the case list.  Other files keep the two tabs.

    Parameters
    ----------
    tab : {"profiles", "convergence", "torques", "tracking"}, optional
        The tab shown first, and the time panel's timeline accordingly (the last two with
        ``robot`` only).
    robot : bool, optional
        Add the robot tabs.

    Returns
    -------
    rerun.blueprint.Blueprint
    """
    tabs = ["profiles", "convergence", *(name for _, name, _ in _ROBOT_TABS if robot)]
    if tab not in tabs:
        raise ValueError(f"tab must be one of {', '.join(map(repr, tabs))}, got {tab!r}")
    # The series colours are the same in the four views: one legend (position's) is the key;
    # legends are toggled in the selection panel.
    legend = rrb.PlotLegend(corner="RightTop", visible=True)
    no_legend = rrb.PlotLegend(visible=False)
    profiles = [
        rrb.TimeSeriesView(
            origin=f"/{d}",
            contents="$origin/**",
            name=d,
            plot_legend=legend if d == "position" else no_legend,
        )
        for d in DERIVATIVES
    ]
    convergence = [
        rrb.TimeSeriesView(
            origin=f"/convergence/{q}",
            contents="$origin/**",
            name=f"{_TRACE_TITLES[q]} (timeline: iteration)",
            plot_legend=legend,
        )
        for q in TRACE_QUANTITIES
    ]
    robot_tabs = [
        rrb.Horizontal(
            rrb.TimeSeriesView(origin=f"/{signal}", contents="$origin/**",
                               name=f"{title} ({SIGNAL_UNITS[signal]})", plot_legend=legend),
            rrb.TextLogView(origin="/info", contents="$origin/**", name=f"cases ({name})"),
            column_shares=[3, 1],
            name=name,
        )
        for signal, name, title in _ROBOT_TABS if robot
    ]
    root = rrb.Tabs(
        rrb.Horizontal(
            rrb.Grid(*profiles, grid_columns=2),
            rrb.TextLogView(origin="/info", contents="$origin/**", name="cases"),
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
