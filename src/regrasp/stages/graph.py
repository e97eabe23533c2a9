"""Stage ``graph``: the discrete switching graph of the sampled contacts."""

import numpy as np

from .. import tables
from ..files import read_json
from ..progress import Progress
from ..status import guard


def run(in_contacts, in_json, friction, out_grasps, out_stats, out_json):
    """Every FC 4-subset of the contacts, its hinge groups and components.

    Writes the ``grasps`` and ``stats`` tables and a status; ``friction`` is
    the config section (``mu``, ``cone_edges``, ``margin``).
    """
    from .. import switching

    status = read_json(in_json)

    def empty():
        tables.write_table(tables.empty("grasps"), out_grasps, params={"status": "rejected"})
        tables.write_table(tables.empty("stats"), out_stats, params={"status": "rejected"})

    def work():
        points, normals, center, radius = tables.read_contacts(in_contacts)
        with Progress("graph", 0, "subsets") as bar:
            graph = switching.SwitchingGraph.from_contacts(
                points, normals, mu=friction["mu"], cone_edges=friction["cone_edges"],
                margin=friction["margin"], center=center, radius=radius, progress=bar.update)
        params = dict(graph.params, n_points=graph.n_points)
        st = graph.stats()
        st["object_diagonal"] = float(status.get("diagonal", np.nan))
        tables.write_table(tables.grasps_table(graph), out_grasps, params=params)
        tables.write_table(tables.stats_table(st), out_stats, params=params)
        return dict(status, n_grasps=st["n_grasps"], n_edges=st["n_edges"],
                    n_components=st["n_components"], seconds=st["seconds"])

    guard("graph", status, work, empty, out_json)
