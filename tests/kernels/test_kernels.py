"""The compiled kernels' cache (regrasp.kernels): any change to a kernel or a tolerance recompiles.

numba's own cache checks only the file of the function it compiled, so a
kernel that inlines a changed helper from another file would load stale code.
"""

import shutil

import numba

from regrasp import kernels


def _copy(tmp_path):
    pkg = tmp_path / "regrasp"
    shutil.copytree(kernels._HERE, pkg / "kernels", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(kernels._HERE.parent / "constants.py", pkg / "constants.py")
    return pkg


def test_the_key_is_the_sources_and_changes_with_any_of_them(tmp_path):
    pkg = _copy(tmp_path)
    key = kernels.source_key(pkg / "kernels")
    assert key == kernels.CACHE_KEY == kernels.source_key()
    for name in ("kernels/simplex.py", "kernels/closure.py", "constants.py"):
        path = pkg / name
        text = path.read_text()
        path.write_text(text + "\n# changed\n")
        assert kernels.source_key(pkg / "kernels") != key, name
        path.write_text(text)
        assert kernels.source_key(pkg / "kernels") == key


def test_kernels_are_cached_under_the_key_and_numba_is_left_alone():
    from regrasp.kernels import closure, simplex

    before = numba.config.CACHE_DIR
    for dispatcher in (closure._batch_parallel, closure.solve_grasp, simplex.ratio):
        path = dispatcher._cache._cache_path
        assert path.startswith(kernels.cache_dir()), path
        assert f"numba-{kernels.CACHE_KEY}" in path
    assert numba.config.CACHE_DIR == before  # set only while a kernel is decorated


@numba.njit
def _sized(out, n):
    numba.literally(n)
    for i in range(n):
        out[i] = n + i


def test_call_literal_finds_the_specialisation_and_gives_the_same_result():
    import numpy as np
    from numba.core import types

    for n in (3, 5, 3):
        out = np.zeros(8)
        kernels.call_literal(_sized, out, n, literal=1)
        assert out.tolist() == [n + i for i in range(n)] + [0.0] * (8 - n)
        # the specialisation is there, so later calls skip numba's re-typing
        assert (numba.typeof(out), types.literal(n)) in _sized.overloads
    assert len(_sized.overloads) == 2  # one per size, none for run-time ints


def test_the_closure_kernels_are_called_through_their_specialisations():
    import numpy as np

    from regrasp.kernels import closure

    rng = np.random.default_rng(0)
    W = rng.normal(size=(8, 8, 6))  # 8 cone edges: the specialisations the suite has
    g = np.array([[0, 1, 2, 3], [0, 1, 2, 4], [4, 5, 6, 7]], np.int64)
    out = [(np.empty(3, np.int8), np.empty(3)) for _ in range(3)]
    closure.fc_batch_kernel(W, g, *out[0], 1e-9, parallel=True)
    closure.fc_batch_kernel(W, g, *out[1], 1e-9, parallel=False)
    closure.fc_runs_kernel(W, g, *out[2], 1e-9)
    for st, dp in out[1:]:
        assert (st == out[0][0]).all() and np.allclose(dp, out[0][1], rtol=0, atol=1e-12)
    for kernel in (closure._batch_parallel, closure._batch_serial, closure._batch_warm):
        assert all(isinstance(t, numba.core.types.Literal)
                   for sig in kernel.overloads for t in sig[-3:])
