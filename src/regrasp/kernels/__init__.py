"""Compiled (numba) kernels, one module per concept they serve.

Private: the public modules call them and keep the exact references (HiGHS)
that the tests compare them with.

- :mod:`.simplex`    simplex steps shared by the two solvers below (inlined)
- :mod:`.closure`    the force-closure decision of one grasp (:mod:`regrasp.grasp.closure`)
- :mod:`.enumerate`  FC d-subsets by heads, compaction, union-find (:mod:`regrasp.discrete.switching`)
- :mod:`.search`     widest-bottleneck search over hinge groups (:mod:`regrasp.discrete.search`)
- :mod:`.lp`         batches of small dense LPs, Chebyshev centres (:mod:`regrasp.continuous.lp`)
- :mod:`.cones`      sub-cone choices by covering radius, hopeless tuples
  (:mod:`regrasp.continuous.cones`)
- :mod:`.pieces`     piece rows, their Chebyshev LPs and boxes, fitted stresses
  (:mod:`regrasp.continuous.pieces`, :mod:`regrasp.continuous.rows`)
- :mod:`.edges`      the edge search: witness extension, joint LPs
  (:mod:`regrasp.continuous.edges`)
- :mod:`.slides`     candidate two-finger slides of a grasp (:mod:`regrasp.discrete.slides.plans`)
- :mod:`.friction`   the bisection of each grasp's critical friction (:mod:`regrasp.discrete.friction`)

Every kernel is decorated with :func:`njit` (``numba.njit(cache=True)``),
which caches it under a folder named by a hash of all the kernels' sources
and :mod:`regrasp.constants` (:data:`CACHE_KEY`): numba's own cache would
not notice a change in a helper another file inlines.
"""

import hashlib
import os
import pathlib

_HERE = pathlib.Path(__file__).resolve().parent


def source_key(folder=_HERE):
    """A hash of every kernel's source (in ``folder``) and of :mod:`regrasp.constants`.

    numba's on-disk cache checks only the file of the function it compiled,
    not the files of the kernels that function inlines (numba issue #1833),
    nor the constants it froze in. Caching under a folder named by this key
    makes any change to a kernel or a tolerance recompile every kernel.
    """
    h = hashlib.sha256()
    folder = pathlib.Path(folder)
    for path in sorted(folder.glob("*.py")) + [folder.parent / "constants.py"]:
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


#: The folder name of this source's compiled kernels (``numba-<key>``).
CACHE_KEY = source_key()


def cache_dir():
    """Where the kernels are cached: ``numba-<CACHE_KEY>`` under ``NUMBA_CACHE_DIR`` when
    set, else under this package's ``__pycache__`` (or ``~/.cache/regrasp`` when that is
    not writable)."""
    base = os.environ.get("NUMBA_CACHE_DIR")
    if not base:
        tree = _HERE / "__pycache__"
        writable = os.access(tree if tree.exists() else _HERE, os.W_OK)
        base = str(tree) if writable else os.path.join(os.path.expanduser("~"), ".cache",
                                                       "regrasp")
    return os.path.join(base, f"numba-{CACHE_KEY}")


def njit(**options):
    """``numba.njit(cache=True, **options)``, cached under :func:`cache_dir`.

    numba picks a function's cache folder when it is decorated; the folder is
    set only for that moment, so other numba code in the process is not
    affected.
    """
    import numba

    def decorate(func):
        old = numba.config.CACHE_DIR
        numba.config.CACHE_DIR = cache_dir()
        try:
            return numba.njit(cache=True, **options)(func)
        finally:
            numba.config.CACHE_DIR = old
    return decorate


def call_literal(kernel, *args, literal=0):
    """Call ``kernel(*args)`` whose last ``literal`` arguments it specialises on as
    ``numba.literally`` integers (the sizes that fix its trip counts).

    numba re-types such a call each time before it finds the compiled
    specialisation, which costs 35--140 ms a call (more than a slide group's tests
    take). This looks the specialisation up by its argument types and calls it
    directly; the first call of a specialisation goes through numba (compiling or
    loading it from the cache).
    """
    from numba import typeof
    from numba.core import types

    head = len(args) - literal
    key = tuple(typeof(a) for a in args[:head]) + tuple(types.literal(int(a))
                                                       for a in args[head:])
    compiled = kernel.overloads.get(key)
    if compiled is None:
        return kernel(*args)
    return compiled.entry_point(*args)
