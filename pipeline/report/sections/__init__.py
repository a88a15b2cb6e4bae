"""The report's sections, one module each; every module's ``section(run)`` returns a
:class:`pipeline.report.blocks.Section`, or None when the run has nothing for it.

Which sections a run gets is decided in :mod:`pipeline.report.build` from the run's kind.
"""
