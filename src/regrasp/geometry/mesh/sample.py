"""Contact sampling: contacts with inward normals spread evenly over a surface and its parts.

Every part gets an area-proportional share of the contacts (:func:`_shares`);
candidates drawn uniformly by area are thinned by farthest point sampling,
so contacts are spread like blue noise and every prefix is spread evenly.
"""

import numpy as np

from .repair import _is_closed

#: Contact sampling: candidates drawn per contact before farthest point sampling.
OVERSAMPLE = 10


def _shares(count, part_area):
    """Contacts per part: area-proportional, at least one per part if count allows.

    Parameters
    ----------
    count : int
    part_area : (P,) float

    Returns
    -------
    (P,) int64, summing to ``count``
    """
    total = part_area.sum()
    quota = count * part_area / total
    n = np.floor(quota).astype(np.int64)
    positive = part_area > 0
    if count >= positive.sum():
        n[positive & (n == 0)] = 1
    # remove from the most over-served parts, add to the most under-served
    while n.sum() > count:
        excess = np.where(n > 1, n - quota, -np.inf)
        n[np.argmax(excess)] -= 1
    while n.sum() < count:
        n[np.argmax(np.where(positive, quota - n, -np.inf))] += 1
    return n


def sample_contacts(mesh, count, seed=0, face_part=None, face_facet=None):
    """Contacts with inward normals spread evenly over a surface and its parts.

    Every part gets an area-proportional share of ``count`` (at least one per
    part of positive area when ``count`` allows; when it does not, the largest
    parts get one each). ``OVERSAMPLE`` times as many candidates as contacts
    are drawn uniformly by area within each part, then contacts are chosen by
    farthest point sampling over all candidates, a part dropping out once it
    has its share: points are spread like blue noise and every prefix of the
    result is itself spread evenly. Same ``seed``, same arrays.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        A closed mesh with outward face normals, F faces.
    count : int
        Contacts wanted (>= 1).
    seed : int
    face_part : (F,) int or None
        Part of every face (``part_of_faces``); None for one part.
    face_facet : (F,) int or None
        Facet of every face (``PlanarFacets.face_facet``); None for -1.

    Returns
    -------
    points : (count, 3) float64
        On the surface, in farthest-point order.
    normals : (count, 3) float64
        Inward unit normals (the face normals negated).
    face : (count,) int64
    part : (count,) int64
    facet : (count,) int64
    """
    count = int(count)
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    n_faces = len(mesh.faces)
    if n_faces == 0:
        raise ValueError("mesh has no faces")
    if not _is_closed(mesh):
        raise ValueError("mesh must be closed (watertight) with outward normals")
    area = np.asarray(mesh.area_faces, dtype=np.float64)

    def per_face(values, name, default):
        if values is None:
            return np.full(n_faces, default, dtype=np.int64)
        values = np.asanyarray(values)
        if values.shape != (n_faces,):
            raise ValueError(f"{name} must be ({n_faces},), got {values.shape}")
        if not np.issubdtype(values.dtype, np.integer):
            raise ValueError(f"{name} must be integer, got {values.dtype}")
        return values.astype(np.int64)

    face_part = per_face(face_part, "face_part", 0)
    face_facet = per_face(face_facet, "face_facet", -1)
    if face_part.min() < 0:
        raise ValueError("face_part must be >= 0")
    part_area = np.bincount(face_part, weights=area)
    shares = _shares(count, part_area)

    cand, cand_face, cand_part = _candidates(mesh, area, face_part, shares, seed)
    chosen = _farthest_points(cand, cand_part, shares, count)
    face = cand_face[chosen]
    # from the triangles themselves: trimesh's face_normals zero a face whose cross
    # product is below an absolute 1e-12, every face of a mesh a micrometre across
    tri = np.asarray(mesh.triangles, dtype=np.float64)[face]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals = -cross / np.linalg.norm(cross, axis=1)[:, None]
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    return (np.ascontiguousarray(cand[chosen]), np.ascontiguousarray(normals), face,
            cand_part[chosen], face_facet[face])


def _candidates(mesh, area, face_part, shares, seed):
    """``OVERSAMPLE`` uniform points by area per contact share, within every part.

    Returns the points ``(m, 3)``, their faces and their parts ``(m,)``.
    """
    rng = np.random.default_rng(seed)
    cand_face, cand_part = [], []
    for p in np.flatnonzero(shares):
        faces_p = np.flatnonzero(face_part == p)
        weights = area[faces_p] / area[faces_p].sum()
        m = OVERSAMPLE * int(shares[p])
        cand_face.append(faces_p[rng.choice(len(faces_p), size=m, p=weights)])
        cand_part.append(np.full(m, p, dtype=np.int64))
    cand_face = np.concatenate(cand_face)
    cand_part = np.concatenate(cand_part)
    tri = np.asarray(mesh.triangles, dtype=np.float64)[cand_face]
    a, b = rng.random((2, len(cand_face), 1))
    fold = (a + b) > 1
    a, b = np.where(fold, 1 - a, a), np.where(fold, 1 - b, b)
    cand = tri[:, 0] + a * (tri[:, 1] - tri[:, 0]) + b * (tri[:, 2] - tri[:, 0])
    return cand, cand_face, cand_part


def _farthest_points(cand, cand_part, shares, count):
    """Farthest point sampling of ``count`` candidates, a part leaving once it has its share.

    Returns the indices chosen, in order.
    """
    left = shares.copy()
    eligible = np.ones(len(cand), dtype=bool)
    dist = np.full(len(cand), np.inf)
    chosen = np.empty(count, dtype=np.int64)
    for i in range(count):
        j = int(np.argmax(np.where(eligible, dist, -1.0)))
        chosen[i] = j
        eligible[j] = False
        p = cand_part[j]
        left[p] -= 1
        if left[p] == 0:
            eligible[cand_part == p] = False
        dist = np.minimum(dist, ((cand - cand[j]) ** 2).sum(axis=1))
    return chosen
