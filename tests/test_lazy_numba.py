"""numba (the extra navkit[fast], about 100 MiB of resident memory once its compiled code is
loaded) is imported only by a process that measures distances with the numba kernel."""

from __future__ import annotations

import os
import subprocess
import sys

from conftest import require_extra

_PLAN_A_TICK = """
import sys, numpy as np, navkit
planner = navkit.build_local_planner("enhanced")
planner.plan(navkit.RobotState(0.0, 0.0, 0.0), (5.0, 0.0), navkit.observations([[2.0, 0.0]], 0.25, 0.0))
print("numba" in sys.modules)
"""


def _numba_loaded(code: str, kernel: str | None) -> bool:
    env = {k: v for k, v in os.environ.items() if k != "NAVKIT_KERNEL"}
    if kernel is not None:
        env["NAVKIT_KERNEL"] = kernel
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    return out.stdout.strip().splitlines()[-1] == "True"


def test_importing_navkit_and_its_command_line_does_not_load_numba():
    require_extra("numba", "fast")
    code = "import sys, navkit, navkit.local_planner, navkit.cli.commands, navkit.experiments.sweep.run\n"
    code += "print('numba' in sys.modules)"
    assert not _numba_loaded(code, None)


def test_a_tick_loads_numba_only_with_the_numba_kernel():
    require_extra("numba", "fast")
    assert _numba_loaded(_PLAN_A_TICK, None)  # the default where navkit[fast] is installed
    assert _numba_loaded(_PLAN_A_TICK, "numba")
    assert not _numba_loaded(_PLAN_A_TICK, "numpy")
