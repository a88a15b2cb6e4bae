"""``python -m pipeline.report RUN_DIR [OUT_DIR]``: see :func:`pipeline.report.build.main`."""

from .build import main

raise SystemExit(main())
