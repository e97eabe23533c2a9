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
