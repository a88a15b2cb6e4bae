"""Rerun recordings of solved cases: columnar logging per worker, blueprint, subset extraction.

One ``.rrd`` file per chunk of cases.  Every file carries the same application id
(:data:`APP_ID`) and the same recording id, so the viewer pools all files of a run into one
recording (``rerun a.rrd b.rrd ...`` or ``rerun rrd merge``).  Files are written atomically: to a
temporary ``.<name>.<pid>.<random>.tmp`` in the same directory, the stream is closed (footer
written), then ``os.replace`` gives it its final name.

Modules:

- :mod:`.entities`: what a file holds (:class:`CaseRecording`, many cases as arrays:
  :class:`CaseBlock`), the entity layout, series names, colours, info text;
- :mod:`.batches`: the column batches (k series of one entity) written, read back and cut;
- :mod:`.signals`: a robot joint's torques, their limits and tracking errors, thinned;
- :mod:`.write`: :func:`write_chunk_recording`, the inputs checked once (:func:`recordable_cases`,
  :func:`recording_problem`), then logged in column batches;
- :mod:`.streams`: the one Rerun stream per process and thread, switched from file to file;
- :mod:`.blueprint`: the viewer's default layout;
- :mod:`.read`: the files read back with Rerun's reader;
- :mod:`.extract`: a few cases copied to a small file;
- :mod:`.executable`: the ``rerun`` executable, ``rrd verify`` and ``rrd merge``;
- :mod:`.viewer`: the native or web viewer.
"""

from __future__ import annotations

from ..errors import RecordingError
from .blueprint import default_blueprint
from .entities import (
    APP_ID,
    DERIVATIVES,
    LIMIT_METHODS,
    METHOD_COLORS,
    METHODS,
    ROBOT_COLORS,
    SHADE_RANGE,
    SIGNAL_UNITS,
    SIGNALS,
    TRACE_QUANTITIES,
    WAYPOINTS,
    CaseBlock,
    CaseRecording,
    case_list,
    case_shades,
    info_entity,
    profile_entity,
    series_color,
    series_name,
    series_text,
    shade,
    trace_entity,
)
from .executable import merge_recordings, rerun_cli, verify
from .extract import extract_cases
from .read import case_entity_filters, read_batches, read_info, read_recording, recording_ids
from .viewer import (
    busy_ports,
    free_ports,
    grpc_url,
    open_viewer,
    send_to_viewer,
    serve_files,
    viewer_command,
    web_viewer_url,
)
from .write import MAX_TIME, recordable_cases, recording_problem, write_chunk_recording

__all__ = [
    "APP_ID",
    "DERIVATIVES",
    "SIGNALS",
    "SIGNAL_UNITS",
    "LIMIT_METHODS",
    "METHODS",
    "METHOD_COLORS",
    "ROBOT_COLORS",
    "TRACE_QUANTITIES",
    "WAYPOINTS",
    "SHADE_RANGE",
    "CaseRecording",
    "CaseBlock",
    "case_list",
    "RecordingError",
    "MAX_TIME",
    "recording_problem",
    "recordable_cases",
    "write_chunk_recording",
    "default_blueprint",
    "read_recording",
    "read_batches",
    "read_info",
    "recording_ids",
    "extract_cases",
    "case_entity_filters",
    "profile_entity",
    "trace_entity",
    "info_entity",
    "series_text",
    "series_name",
    "series_color",
    "case_shades",
    "shade",
    "rerun_cli",
    "viewer_command",
    "web_viewer_url",
    "grpc_url",
    "open_viewer",
    "serve_files",
    "send_to_viewer",
    "free_ports",
    "busy_ports",
    "verify",
    "merge_recordings",
]
