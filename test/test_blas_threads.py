"""Math threads are pinned before numpy loads: in every node and tool (each console script's
module, imported in a fresh interpreter), in a started node process, and configurable."""
import ast
import json
import os
import subprocess
import sys
import time

import pytest

from conftest import REPO
from ros_helpers import Proc

PACKAGES = ["interaction_learning", "nao_retarget", "nao_sim_bridge", "interaction_bringup"]
BLAS_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
             "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS", "INTERACTION_LEARNING_BLAS_THREADS")


def _entry_modules():
    out = []
    for pkg in PACKAGES:
        tree = ast.parse((REPO / pkg / "setup.py").read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Dict):
                for k, v in zip(node.keys, node.values):
                    if isinstance(k, ast.Constant) and k.value == "console_scripts":
                        out += [e.value.split("=")[1].split(":")[0].strip() for e in v.elts]
    return out


def _clean_env(**extra):
    env = {k: v for k, v in os.environ.items() if k not in BLAS_VARS}
    env.update(extra)
    return env


PROBE = """
import importlib, json, sys
importlib.import_module(sys.argv[1])
import numpy
from threadpoolctl import threadpool_info
blas = [i for i in threadpool_info() if i["user_api"] == "blas"]
print(json.dumps({"threads": [i["num_threads"] for i in blas]}))
"""


def test_package_import_loads_no_numpy():
    code = ("import sys, interaction_learning, interaction_learning.blas_threads, "
            "interaction_learning.nodes, interaction_learning.cli; print('numpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], env=_clean_env(), capture_output=True,
                         text=True, check=True).stdout
    assert out.strip() == "False"
    # The lazy names still work.
    code = "import interaction_learning as il; print(il.InteractionLibrary.__name__, il.algorithm_names())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.startswith("InteractionLibrary") and "pm_im" in out


def test_every_node_and_tool_pins_blas_before_numpy_loads():
    pytest.importorskip("threadpoolctl")
    modules = _entry_modules()
    assert len(modules) >= 10
    procs = {m: subprocess.Popen([sys.executable, "-c", PROBE, m], env=_clean_env(),
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for m in modules}
    bad = {}
    for m, p in procs.items():
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, f"{m}: {err[-500:]}"
        threads = json.loads(out.strip().splitlines()[-1])["threads"]
        if not threads or max(threads) != 1:
            bad[m] = threads
    assert not bad, f"BLAS not pinned to 1 thread (module imports numpy before blas_threads?): {bad}"


def test_thread_count_is_configurable_and_the_user_wins():
    pytest.importorskip("threadpoolctl")
    mod = "interaction_learning.cli.train"
    run = lambda env: json.loads(subprocess.run(  # noqa: E731
        [sys.executable, "-c", PROBE, mod], env=env, capture_output=True, text=True,
        check=True).stdout.strip().splitlines()[-1])["threads"]
    assert max(run(_clean_env(INTERACTION_LEARNING_BLAS_THREADS="2"))) == 2
    assert max(run(_clean_env(OPENBLAS_NUM_THREADS="2"))) == 2
    bad = subprocess.run([sys.executable, "-c", PROBE, mod], capture_output=True, text=True,
                         env=_clean_env(INTERACTION_LEARNING_BLAS_THREADS="zero"))
    assert bad.returncode != 0 and "INTERACTION_LEARNING_BLAS_THREADS='zero'" in bad.stderr


def _startup_line(env, wait=20.0):
    p = Proc("skeleton_ingest", env=env)
    try:
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline:
            line = p.popen.stdout.readline()
            if "math libraries:" in line:
                return line
            if not line and not p.alive():
                break
        return ""
    finally:
        p.stop()


def test_a_started_node_process_runs_with_one_blas_thread(installed_env):
    pytest.importorskip("threadpoolctl")
    env = {k: v for k, v in installed_env.items() if k not in BLAS_VARS}
    line = _startup_line(env)
    assert "1 BLAS thread (" in line and "threadpoolctl" in line, line
    line = _startup_line(dict(env, INTERACTION_LEARNING_BLAS_THREADS="2"))
    assert "2 BLAS threads (" in line, line


def test_measured_without_threadpoolctl_reads_openblas(monkeypatch):
    """The fallback (no threadpoolctl): OpenBLAS found through numpy's build config."""
    tpc = pytest.importorskip("threadpoolctl")
    import numpy  # noqa: F401  (loads the BLAS, so threadpoolctl lists it)
    from interaction_learning import blas_threads
    real = max(i["num_threads"] for i in tpc.threadpool_info() if i["user_api"] == "blas")
    monkeypatch.setitem(sys.modules, "threadpoolctl", None)    # import now fails
    m = blas_threads.measured()
    if m["source"] == "environment":
        pytest.skip(f"numpy's BLAS is not an OpenBLAS we can query here ({m['library']})")
    assert m["source"] == "numpy config + OpenBLAS"
    assert m["threads"] == real
