"""Hand constraints: where a hand's fingers may be (docs/design.md §9).

Three kinds, the ``hand`` config section (a per-object ``<name>.hand.yaml`` beside the
object overrides them):

- ``min_separation``: any two fingers at least this far apart (a fraction of the
  object's diagonal): fingertips have a size;
- ``keep_out``: half-spaces ``[a, b, c, d]`` in object coordinates; no finger where
  ``a x + b y + c z > d``;
- ``table``: the object rests on a support plane; ``{up: [0, 0, 1], clearance: 0.1}``
  forbids fingers less than ``clearance`` times the diagonal above the object's lowest
  point along ``up``.

They hold at every grasp a plan holds (the spare finger's landing included: the grasp of
the old and the new fingers together) and at every slide sample.
"""

import numpy as np

#: The constraint keys of the ``hand`` section (``spare_finger`` is the hand's build).
KEYS = ("min_separation", "keep_out", "table")


def check(cfg, where="config.yaml"):
    """Raise ValueError naming the key (and ``where``) for what the schema cannot say."""
    for i, plane in enumerate(cfg.get("keep_out") or []):
        if not np.isfinite(plane).all() or not np.any(plane[:3]):
            raise ValueError(f"{where}: bad value for 'hand.keep_out': item {i + 1}: "
                             f"{plane} has a zero normal (a, b, c) or a non-finite number")
    table = cfg.get("table")
    if table is not None and not np.any(table["up"]):
        raise ValueError(f"{where}: bad value for 'hand.table.up': {table['up']} is zero")


class Hand:
    """The constraints of one object's plans, in its coordinates.

    Parameters
    ----------
    cfg : dict
        The ``hand`` section (its constraint keys; missing ones are off).
    diagonal : float
        The object's diagonal (``min_separation`` and the table's clearance are shares).
    vertices : (v, 3) float or None
        The object's surface points (the table's lowest point; needed with ``table``).
    """

    def __init__(self, cfg, diagonal, vertices=None):
        check(cfg)
        self.cfg = {k: cfg.get(k) for k in KEYS}
        self.separation = float(cfg.get("min_separation") or 0.0) * float(diagonal)
        self.planes = np.asarray(cfg.get("keep_out") or [], dtype=np.float64).reshape(-1, 4)
        self.up = None
        table = cfg.get("table")
        if table is not None:
            up = np.asarray(table["up"], dtype=np.float64)
            self.up = up / np.linalg.norm(up)
            low = float((np.asarray(vertices, dtype=np.float64) @ self.up).min())
            self.floor = low + float(table["clearance"]) * float(diagonal)

    @property
    def active(self):
        """Whether any constraint is set."""
        return self.separation > 0 or len(self.planes) > 0 or self.up is not None

    def place_ok(self, pos):
        """Whether a finger may be at each position ``pos`` (..., 3): keep-out and table."""
        pos = np.asarray(pos, dtype=np.float64)
        ok = np.ones(pos.shape[:-1], bool)
        for a, b, c, d in self.planes:
            ok &= pos @ np.array([a, b, c]) <= d
        if self.up is not None:
            ok &= pos @ self.up >= self.floor
        return ok

    def grasps_ok(self, pos):
        """Whether every grasp of fingers at ``pos`` (T, f, 3) keeps every constraint."""
        pos = np.asarray(pos, dtype=np.float64)
        ok = self.place_ok(pos).all(axis=1)
        if self.separation > 0:
            f = pos.shape[1]
            for i in range(f):
                for j in range(i + 1, f):
                    ok &= np.linalg.norm(pos[:, i] - pos[:, j], axis=1) >= self.separation
        return ok

    def line_ok(self, a, b):
        """Whether fingers moving on straight lines from ``a`` to ``b`` (f, 3), all at
        once and at proportional speeds, keep every constraint all the way: exact (a
        keep-out half-space's complement and the table's side are convex, so the ends
        decide; two fingers' distance is least where the derivative of its square is 0)."""
        return not self.line_why(a, b)

    def line_why(self, a, b, ids=None, what="contact"):
        """Why a straight move from ``a`` to ``b`` (as :meth:`line_ok`) breaks a constraint
        ("" when it does not): :meth:`why` at an end, or where two fingers come too close."""
        a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
        for end in (a, b):
            why = self.why(end, ids, what)
            if why:
                return why
        for i in range(len(a) if self.separation > 0 else 0):
            for j in range(i + 1, len(a)):
                d0, dv = a[i] - a[j], (b[i] - a[i]) - (b[j] - a[j])
                vv = float(dv @ dv)
                t = min(max(-float(d0 @ dv) / vv, 0.0), 1.0) if vv > 0 else 0.0
                if np.linalg.norm(d0 + t * dv) < self.separation:
                    return f"at {t:.2f} of the move, " + self.why((1 - t) * a + t * b, ids,
                                                                   what)
        return ""

    def far(self, points):
        """``(n, n)`` bool: whether two fingers may be at points ``i`` and ``j`` at once."""
        points = np.asarray(points, dtype=np.float64)
        dist = np.linalg.norm(points[:, None] - points[None], axis=-1)
        return dist >= self.separation

    def why(self, pos, ids=None, what="contact"):
        """Why fingers at ``pos`` (f, 3) break a constraint ("" if they do not): the
        constraint and the finger, with the ``what`` (contact, facet) it is on when ``ids``
        are given."""
        pos = np.asarray(pos, dtype=np.float64)

        def on(*fs):
            if ids is None:
                return ""
            return f" ({what}{'s' if len(fs) > 1 else ''} " + \
                ", ".join(str(int(ids[f])) for f in fs) + ")"

        for f, p in enumerate(pos):
            for i, (a, b, c, d) in enumerate(self.planes):
                if p @ np.array([a, b, c]) > d:
                    return f"finger {f + 1}{on(f)} is in hand.keep_out item {i + 1}"
            if self.up is not None and p @ self.up < self.floor:
                return f"finger {f + 1}{on(f)} is within hand.table's clearance of the table"
        for i in range(len(pos)):
            for j in range(i + 1, len(pos)):
                if np.linalg.norm(pos[i] - pos[j]) < self.separation:
                    return (f"fingers {i + 1} and {j + 1}{on(i, j)} are closer than "
                            "hand.min_separation")
        return ""


def read_file(path, schema):
    """The constraint keys of a ``<name>.hand.yaml`` (validated against the ``hand``
    section of ``schema``); ValueError naming the file and the key."""
    import jsonschema
    import yaml

    try:
        with open(path) as f:
            cfg = yaml.safe_load(f)
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"{path}: cannot be read as YAML: {exc}") from None
    if cfg is None:
        cfg = {}
    if not isinstance(cfg, dict):
        raise ValueError(f"{path}: must be a mapping of hand keys, got {type(cfg).__name__}")
    sub = dict(schema, properties={k: v for k, v in schema["properties"].items() if k in KEYS})
    errors = list(jsonschema.Draft202012Validator(sub).iter_errors(cfg))
    if errors:
        err = jsonschema.exceptions.best_match(errors)
        key = ".".join(["hand", *(str(p) for p in err.absolute_path if isinstance(p, str))])
        raise ValueError(f"{path}: bad value for '{key}': {err.message}")
    check(cfg, path)
    return cfg
