"""Pool workers forked inside a study's process do not inherit its Python SIGTERM handler.

A study's forked process (:mod:`flapopt.studies.runner`) handles SIGTERM in Python (it ends its own
children first). A pool worker that inherited that handler could miss the SIGTERM of
``Pool.terminate()`` when it lands between the worker's two attempts at the task queue's lock, and
``terminate()`` would then wait forever (an intermittent hang of ``flapopt reproduce``). Each pool of
flapopt therefore starts its workers with SIGTERM at its default (:func:`flapopt.ocp.parallel.worker_signals`).
"""

import multiprocessing as mp
import signal

import pytest

from flapopt.design.wing_design_search import parallel_map
from flapopt.ocp.parallel import solve_many
from flapopt.studies.runner import run_forked

pytestmark = pytest.mark.skipif("fork" not in mp.get_all_start_methods(), reason="needs fork")


def _dispositions(_):
    return (signal.getsignal(signal.SIGTERM) == signal.SIG_DFL, signal.getsignal(signal.SIGINT) == signal.SIG_IGN)


def test_parallel_map_workers_in_a_study_process_have_the_default_sigterm():
    def study():
        assert signal.getsignal(signal.SIGTERM) not in (signal.SIG_DFL, signal.SIG_IGN)  # the runner's handler
        return parallel_map(_dispositions, range(4), workers=2)

    (out, _) = run_forked([study, lambda: None], workers=2)
    assert out == [(True, True)] * 4


def test_solve_many_workers_in_a_study_process_have_the_default_sigterm(osc):
    nlp, _ = osc

    def solve(_):
        if signal.getsignal(signal.SIGTERM) != signal.SIG_DFL or signal.getsignal(signal.SIGINT) != signal.SIG_IGN:
            raise RuntimeError("a pool worker inherited its parent's signal handlers")
        return nlp.solve()

    def study():
        # early stop: the pool is terminated with work left, the case that hung
        sols = solve_many(solve, range(6), nlp=nlp, workers=2, stop=lambda r: len(r) >= 2)
        return [s.success for s in sols]

    (out, _) = run_forked([study, lambda: None], workers=2)
    assert out[:2] == [True, True]


def test_preload_imports_before_the_fork_so_children_share_the_modules():
    import subprocess
    import sys

    # a fresh interpreter: the module is not imported before preload, and a forked child finds it imported
    code = ("import sys\n"
            "from flapopt.studies.runner import preload, run_forked\n"
            "assert 'flapopt.fem.plate' not in sys.modules\n"
            "preload(['flapopt.fem.plate'], figures=True)\n"
            "import matplotlib\n"
            "print(matplotlib.get_backend().lower())\n"
            "print(run_forked([lambda: 'flapopt.fem.plate' in sys.modules, lambda: 1], workers=2))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True).stdout
    assert out.split() == ["agg", "[True,", "1]"]
