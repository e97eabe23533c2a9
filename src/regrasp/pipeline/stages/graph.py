"""Stage ``graph``: the discrete switching graph of the sampled contacts."""

import math
import time

import numpy as np

from ..io import tables
from ...errors import Rejected
from ..io.artifacts import read_json, write_npz
from ..progress import Progress
from ..status import guard


def run(in_contacts, in_json, friction, out_grasps, out_stats, out_json, out_timings=None,
        out_sweep=None):
    """Every FC 4-subset of the contacts, its hinge groups and components, and each one's
    critical friction.

    Writes the ``grasps`` (with ``mu_min``), ``stats`` and ``sweep`` tables, the stage's
    ``timings`` (``graph``: the enumeration with its hinges and components; ``mu_min``;
    ``sweep``; ``total``) and a status; ``friction`` is the config section (``mu``,
    ``cone_edges``, ``margin``, ``sweep``).
    """
    from ...discrete import switching

    status = read_json(in_json)

    def work():
        t0 = time.perf_counter()
        points, normals, center, radius = tables.read_contacts(in_contacts)
        with Progress("graph", 0, "subsets") as bar:
            graph = switching.SwitchingGraph.from_contacts(
                points, normals, mu=friction["mu"], cone_edges=friction["cone_edges"],
                margin=friction["margin"], center=center, radius=radius, progress=bar.update)
        t1 = time.perf_counter()
        graph.mu_min = _mu_min(points, normals, graph.grasps, friction, center, radius,
                               "critical friction")
        t2 = time.perf_counter()
        out = _write(graph, status, 1, out_grasps, out_stats)
        _write_sweep(out_sweep, graph.n_points, graph.d,
                     lambda: iter([(graph.grasps, graph.mu_min)]), friction, out)
        tables.write_timings(out_timings, "graph", [
            ("graph", None, graph.seconds), ("mu_min", None, t2 - t1),
            ("sweep", None, time.perf_counter() - t2), ("total", None, time.perf_counter() - t0)])
        return out

    guard("graph", status, work, lambda: _empty(out_grasps, out_stats, out_timings, out_sweep),
          out_json)


def _mu_min(points, normals, grasps, friction, center, radius, label):
    """Every grasp's critical friction (:func:`regrasp.discrete.friction.mu_min`), with progress."""
    from ...discrete import friction as friction_mod

    with Progress(label, 0, "grasps") as bar:
        return friction_mod.mu_min(points, normals, grasps, friction["mu"],
                                   friction["cone_edges"], friction["margin"], center, radius,
                                   sweep=friction.get("sweep", ()), progress=bar.update)


def _write_sweep(out_sweep, n, d, blocks, friction, stats):
    """The ``sweep`` table: the graph at every level of ``friction.sweep``, and at ``mu``
    (the graph's own ``stats``)."""
    from ...discrete import friction as friction_mod

    if out_sweep is None:
        return
    levels = friction_mod.levels(friction.get("sweep", ()), friction["mu"])
    rows = friction_mod.sweep(n, d, blocks, levels, top=(float(friction["mu"]), stats))
    tables.write_table(tables.table("sweep", rows), out_sweep, params=dict(friction))


def _empty(out_grasps, out_stats, out_timings, out_sweep):
    """Valid empty ``grasps``, ``stats``, ``sweep`` and ``timings`` tables of a rejected
    object."""
    tables.write_table(tables.empty("grasps"), out_grasps, params={"status": "rejected"})
    tables.write_table(tables.empty("stats"), out_stats, params={"status": "rejected"})
    if out_sweep is not None:
        tables.write_table(tables.empty("sweep"), out_sweep, params={"status": "rejected"})
    tables.write_timings(out_timings, "graph", [])


def _write(graph, status, shards, out_grasps, out_stats):
    params = dict(graph.params, n_points=graph.n_points)
    k, rows = len(graph.grasps), 1 << 22  # no whole-table copy of the graph's arrays
    mu_min = graph.mu_min
    blocks = (tables.grasps_block(graph.grasps[a:a + rows], graph.component[a:a + rows],
                                  graph.score[a:a + rows], a,
                                  None if mu_min is None else mu_min[a:a + rows])
              for a in range(0, k, rows))
    tables.write_blocks(blocks if k else iter([tables.grasps_table(graph)]),
                        tables.schema("grasps"), out_grasps, params=params)
    return _write_stats(graph.stats(), status, shards, params, out_stats)


def _write_stats(st, status, shards, params, out_stats):
    st["object_diagonal"] = float(status.get("diagonal", np.nan))
    st["shards"] = int(shards)
    tables.write_table(tables.stats_table(st), out_stats, params=params)
    return dict(status, n_grasps=st["n_grasps"], n_edges=st["n_edges"],
                n_components=st["n_components"], largest_component=st["largest_component"],
                shards=int(shards))


def _shard(item):
    """``"i-of-n"`` (Snakemake's scatter item) as ``(i, n)``."""
    i, n = (int(x) for x in str(item).split("-of-"))
    if not 1 <= i <= n:
        raise ValueError(f"bad shard {item!r}")
    return i, n


def run_shard(in_contacts, in_json, friction, shard, out_shard):
    """One shard (``"i-of-n"``) of the graph's enumeration: the FC grasps of its rank range
    (:func:`regrasp.discrete.switching.shard_spans`), their depths and tests, as an NPZ.

    An object rejected upstream gets an empty shard; one whose contacts fail here gets
    a shard holding only the ``reason``, which the gather turns into the rejection.
    """
    from ...discrete import switching

    i, n = _shard(shard)
    status = read_json(in_json)
    if status.get("status") != "ok":
        write_npz(out_shard, {})
        return
    t0 = time.perf_counter()
    try:
        points, normals, center, radius = tables.read_contacts(in_contacts)
        w, d, _ = switching.graph_wrenches(points, normals, friction["mu"],
                                           friction["cone_edges"], friction["margin"],
                                           center, radius)
    except (ValueError, Rejected) as exc:
        write_npz(out_shard, {"reason": np.array(str(exc))})
        return
    span = switching.shard_spans(len(w), d, n)[i - 1]
    with Progress(f"graph shard {i} of {n}", 0, "subsets") as bar:
        grasps, depth, tests = switching.enumerate_grasps(w, d, progress=bar.update, span=span)
    mu_min = _mu_min(points, normals, grasps, friction, center, radius,
                     f"critical friction, shard {i} of {n}")
    write_npz(out_shard, {"grasps": grasps, "depth": depth, "tests": np.int64(tests),
                          "mu_min": mu_min,
                          "k": np.int64(len(grasps)), "span": np.asarray(span, np.int64),
                          "seconds": np.float64(time.perf_counter() - t0)})


def run_gather(in_shards, in_contacts, in_json, friction, out_grasps, out_stats, out_json,
               out_timings=None, out_sweep=None):
    """The graph of all shards (in shard order): the same ``grasps`` and ``stats`` as
    :func:`run`, with ``shards``. The ``timings`` hold each shard's enumeration (item
    ``shard``, id 1 to n), the ``gather`` and their ``total``.

    Streamed: the shards are read one at a time, twice. The first pass joins their grasps
    in a union-find over dense hinge indices (:class:`regrasp.discrete.hinges.HingeCounts`);
    the second adds the degrees and writes the ``grasps`` rows with their components. The
    memory is 4 bytes per grasp of the whole graph plus one shard, whatever the number of
    shards.
    """
    from ...discrete import hinges, switching

    status = read_json(in_json)

    def work():
        t0 = time.perf_counter()
        sizes, tests, seconds, spans = [], 0, [], []
        for path in in_shards:
            with np.load(path) as z:
                if "reason" in z.files:
                    raise Rejected(str(z["reason"]), in_contacts)
                sizes.append(int(z["k"]))
                tests += int(z["tests"])
                seconds.append(float(z["seconds"]))
                spans.append(tuple(int(x) for x in z["span"]))
        points, normals, center, radius = tables.read_contacts(in_contacts)
        _, d, params = switching.graph_wrenches(points, normals, friction["mu"],
                                                friction["cone_edges"], friction["margin"],
                                                center, radius)
        n = len(points)
        want = switching.shard_spans(n, d, len(in_shards))
        if spans != want:
            raise ValueError(f"the shards cover {spans}, not {want}")
        counts = hinges.HingeCounts(n, d, sum(sizes))
        for path in in_shards:
            with np.load(path) as z:
                counts.add(z["grasps"])
        labels, _ = counts.components()

        def blocks():
            at = 0
            for path, k in zip(in_shards, sizes):
                with np.load(path) as z:
                    g, depth, mu_min = z["grasps"], z["depth"], z["mu_min"]
                counts.degrees(g)
                yield tables.grasps_block(g, labels[at:at + k], depth, at, mu_min)
                at += k

        params = dict(params, n_points=n)
        tables.write_blocks(blocks(), tables.schema("grasps"), out_grasps, params=params)
        st = switching.stats_row(n, counts, tests, math.comb(n, d) - tests, params)
        out = _write_stats(st, status, len(in_shards), params, out_stats)

        def shards():
            for path in in_shards:
                with np.load(path) as z:
                    yield z["grasps"], z["mu_min"]
        _write_sweep(out_sweep, n, d, shards, friction, st)
        gather = time.perf_counter() - t0
        tables.write_timings(out_timings, "graph",
                             [("shard", i, x) for i, x in enumerate(seconds, 1)]
                             + [("gather", None, gather), ("total", None, sum(seconds) + gather)])
        return out

    guard("graph", status, work, lambda: _empty(out_grasps, out_stats, out_timings, out_sweep),
          out_json)
