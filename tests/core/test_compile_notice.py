"""The kernels' first compile is announced (one line), and a process that finds numba's cache
says nothing (issue 24: ~17 s of silence read as a hang)."""

import io
import os
import subprocess
import sys

from pipeline.core import kernels


def test_a_process_with_the_cache_loaded_is_silent():
    kernels.warm_up()
    assert kernels.cached()
    out = io.StringIO()
    kernels._announced = False
    kernels.announce(out)
    assert out.getvalue() == ""


def test_an_empty_cache_is_announced_once_in_one_line(tmp_path):
    code = ("import io, pipeline.core.kernels as k\n"
            "out = io.StringIO(); k.announce(out); k.announce(out)\n"
            "print(k.cached(), repr(out.getvalue()))")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == ("False 'compiling the kernels once (~15 s; numba caches them for "
                                "later runs)\\n'")
    assert r.stderr == ""  # not a terminal: nothing printed at import
