"""What each stage's job needs: peak memory and run time, from the sizes of its inputs.

The workflow's rules declare these (``resources: mem_mb, runtime``) so that a scheduler
can trust them: a cluster job asks for what it will use, and a local run with
``--resources mem_mb=N`` never starts jobs that together exceed N. Each estimate is a
base (the interpreter, numpy, numba's kernels, the libraries a stage imports) plus a
term in what the stage's memory grows with, fitted to measured peaks (the ``max_rss``
of Snakemake's benchmark files and ``/usr/bin/time -v``) with headroom:

============ ============================================ ==========================
stage        grows with                                   measured (2 cores)
============ ============================================ ==========================
load         the object file's size (a point cloud:        66-257 MB (bundled files),
             normals)                                     338 MB (a test's point cloud, CI)
decimate     the loaded mesh's file size (double PLY)     69-263 MB; 1,855 MB for a
                                                          2 M-face sphere (50 MB)
segment      CoACD on the decimated mesh (``target_faces``) 149-403 MB
sample       the decimated mesh                           153-175 MB
graph        its FC grasps (bounded from ``fc_share``,     268-379 MB at 60 contacts,
             the sample stage's estimate)                 2.26 GB at 300 (72.1 M)
graph_shard  its share of the FC grasps                   410-583 MB at 300, 8 shards
graph_gather its shards' files (8 bytes per grasp of the  1.13 GB at 300, 8 shards
             graph, plus one shard)                       2.22 GB at 400, 8 shards
slides       FC grasps (paths, candidates, valid edges)   706-877 MB at 112-326 k
                                                          grasps, 2.7 GB at 4.65 M
plan         FC grasps (the graph, the slide edges)       349-509 MB at 112-326 k
continuous   facets (``max_facets``)                       286-1,208 MB at 40 facets
draw         fixed (open3d measures the coarse panel)     452 MB (banana)
others       fixed                                        219-237 MB
============ ============================================ ==========================

The tests run the workflow and check every job's measured peak against its declared
``mem_mb``. ``runtime`` (minutes) is a generous bound, for schedulers that kill jobs
past it; a retried job (``--retries``) gets ``attempt`` times both.
"""

import math

#: Per stage: (base MB, MB per unit of what it grows with, the unit's name).
MEMORY = {
    "load": (550.0, 25.0, "file_mb"),
    "decimate": (550.0, 35.0, "file_mb"),
    "segment": (600.0, 0.0, None),
    "sample": (400.0, 0.0, None),
    "graph": (550.0, 42e-6, "grasps"),
    "graph_shard": (400.0, 43e-6, "grasps"),
    "graph_gather": (550.0, 1.0, "shard_mb"),
    "slides": (1000.0, 0.45e-3, "grasps"),
    "plan": (600.0, 0.7e-3, "grasps"),
    "continuous": (800.0, 25.0, "facets"),
    "draw": (500.0, 0.0, None),  # 239 MB at most on the bundled objects (no open3d)
    "viewer": (500.0, 0.1e-3, "grasps"),
    "summarise": (400.0, 1.0, "objects"),
    "overview": (400.0, 1.0, "objects"),
}

#: Per stage: (base minutes, minutes per unit[, the unit when not the memory's]).
RUNTIME = {
    "load": (5.0, 0.5),
    "decimate": (5.0, 0.5),
    "segment": (30.0, 0.0),
    "sample": (5.0, 0.0),
    "graph": (5.0, 4e-7, "subsets"),
    "graph_shard": (5.0, 4e-7, "subsets"),
    "graph_gather": (5.0, 0.01),
    "slides": (10.0, 5e-6),
    "plan": (15.0, 2e-6),
    "continuous": (30.0, 0.5),
    "draw": (5.0, 0.0),
    "viewer": (5.0, 1e-6),
    "summarise": (5.0, 0.02),
    "overview": (5.0, 0.02),
}


def subsets(count, d=4):
    """``C(count, d)``: the subsets the graph stage decides."""
    return math.comb(int(count), d)


def grasps_bound(subsets, share=None, samples=0):
    """At most how many FC grasps ``subsets`` subsets hold, from a share of FC subsets
    measured on ``samples`` random ones (:func:`regrasp.discrete.switching.fc_share`): the share
    plus three standard errors and ``3 / samples``; every subset when nothing was
    measured."""
    if not samples or share is None:
        return float(subsets)
    p = float(share)
    bound = p + 3.0 * math.sqrt(p * (1.0 - p) / samples) + 3.0 / samples
    return float(subsets) * min(1.0, bound)


#: Core-seconds the graph stage spends per 4-subset (banana, 300 contacts: 330 M subsets in
#: 207 s on 2 threads; 60 contacts: 0.49 M in 1 s), for the estimate of :func:`graph_budget`.
SUBSET_CORE_SECONDS = 1.3e-6
#: Core-seconds each FC grasp's critical friction takes (banana, 60 contacts: 117 k
#: grasps in 4.2 s on one thread), for the same estimate.
MU_MIN_CORE_SECONDS = 40e-6
#: Bytes a shard file stores per FC grasp (its rows, depth and mu_min), for the gather's
#: estimate.
SHARD_BYTES_PER_GRASP = 32


def graph_budget(count, shards=1, share=None, samples=0, max_gb=16.0, max_hours=24.0):
    """Why an object's discrete graph is over the budget, or None when its jobs fit.

    The estimate is what the jobs declare (:func:`mem_mb`, with :func:`grasps_bound`
    from the sample stage's ``fc_share``), :data:`SUBSET_CORE_SECONDS` of one core per
    subset and :data:`MU_MIN_CORE_SECONDS` per FC grasp: for one job, or for each of ``shards`` shards and their gather (which holds 8
    bytes per grasp of the whole graph whatever the shards).
    """
    n = subsets(count)
    grasps = grasps_bound(n, share, samples)
    hours = (n * SUBSET_CORE_SECONDS + grasps * MU_MIN_CORE_SECONDS) / 3600.0
    head = (f"contacts.count: {int(count)} means {_si(n)} 4-subsets and up to {_si(grasps)} "
            f"FC grasps")
    budget = f"(graph.max_gb: {max_gb:g}, graph.max_hours: {max_hours:g})"
    if shards <= 1:
        gb = mem_mb("graph", grasps=grasps) / 1024.0
        if gb <= max_gb and hours <= max_hours:
            return None
        need = _shards_needed(grasps, hours, max_gb, max_hours)
        advice = (f"; graph.shards: {need} would spread it" if need else
                  "; sharding cannot bring it under: fewer contacts can")
        return (f"{head}: about {hours:.3g} h on one core and {gb:.3g} GB for its graph job, "
                f"over the budget {budget}{advice}")
    shard_gb, gather_gb = _sharded_gb(grasps, shards)
    if shard_gb <= max_gb and gather_gb <= max_gb and hours / shards <= max_hours:
        return None
    need = _shards_needed(grasps, hours, max_gb, max_hours)
    advice = (f"; graph.shards: {need} would spread it" if need and need > shards else
              "; sharding cannot bring it under: fewer contacts can")
    return (f"{head}: about {hours / shards:.3g} h on one core and {shard_gb:.3g} GB for each "
            f"of its {shards} shards, {gather_gb:.3g} GB for their gather, over the budget "
            f"{budget}{advice}")


def _sharded_gb(grasps, shards):
    per = grasps / shards
    shard_mb = per * SHARD_BYTES_PER_GRASP / 2**20
    return (mem_mb("graph_shard", grasps=per) / 1024.0,
            mem_mb("graph_gather", shard_mb=gather_mb([shard_mb] * shards)) / 1024.0)


def _shards_needed(grasps, hours, max_gb, max_hours, most=4096):
    """The fewest shards (a power of 2) whose jobs fit the budget; None when none up to
    ``most`` does (the gather keeps 8 bytes per grasp whatever the shards)."""
    for shards in (2 ** k for k in range(1, 13)):
        if shards > most:
            break
        shard_gb, gather_gb = _sharded_gb(grasps, shards)
        if shard_gb <= max_gb and gather_gb <= max_gb and hours / shards <= max_hours:
            return shards
    return None


def _si(x):
    """A count with a G/M/k suffix (3 significant digits)."""
    for scale, suffix in ((1e9, " G"), (1e6, " M"), (1e3, " k")):
        if x >= scale:
            return f"{x / scale:.3g}{suffix}"
    return f"{x:.3g}"


def gather_mb(shard_mb):
    """What the gather of shard files of these sizes (MB) holds: the union-find and the
    labels of every grasp, then the sweep's union-find (12 of the 32 bytes a shard stores
    per grasp) and one shard read at a time, with its table block."""
    shard_mb = [float(x) for x in shard_mb] or [0.0]
    return sum(shard_mb) * 12.0 / 32.0 + 2.0 * max(shard_mb)


def _amount(stage, size, unit=None):
    """How much of its unit (:data:`MEMORY`) a stage's input has; 0 when not given."""
    unit = unit or MEMORY[stage][2]
    return float(size.get(unit, 0)) if unit else 0.0


def mem_mb(stage, attempt=1, **size):
    """Declared peak memory of a stage's job, in MB (an int).

    ``size`` gives the stage's unit (see :data:`MEMORY`): ``file_mb``, ``grasps``,
    ``shard_mb``, ``facets`` or ``objects``; a missing one counts as 0.
    """
    base, per, _ = MEMORY[stage]
    return int(math.ceil((base + per * _amount(stage, size)) * attempt))


def runtime(stage, attempt=1, **size):
    """Declared run time of a stage's job, in minutes (an int)."""
    base, per, *unit = RUNTIME[stage]
    return int(math.ceil((base + per * _amount(stage, size, *unit)) * attempt))


#: Per stage: the size from which its job takes 2 threads (its kernels run in parallel).
PARALLEL_FROM = {"graph": (2_000_000, "subsets"), "graph_shard": (2_000_000, "subsets"),
                 "slides": (1_000_000, "grasps")}


def threads(stage, **size):
    """Threads a stage's job asks for: 2 from :data:`PARALLEL_FROM` on, else 1.

    At the defaults (60 contacts: 0.49 M subsets, 0.1-0.3 M grasps) the graph and the
    slides take 1: their jobs kept only 1.1 and 1.45 cores busy of the 2 they held.
    """
    if stage not in PARALLEL_FROM:
        return 1
    start, unit = PARALLEL_FROM[stage]
    return 2 if _amount(stage, size, unit) >= start else 1
