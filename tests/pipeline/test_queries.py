"""User query files (regrasp.pipeline.queries)."""

import numpy as np
import pytest

from _helpers import write_queries
from regrasp.pipeline import queries


# --------------------------------------------------------------------------- user queries


CORNERS = np.array([[x, y, z] for x in (-1.0, 1.0) for y in (-1.0, 1.0) for z in (-1.0, 1.0)])


def _query_rows(q, start, goal, offset=0.0):
    rows = []
    for role, ids in (("start", start), ("goal", goal)):
        for i in ids:
            p = CORNERS[i] * (1.0 + offset)
            rows.append((q, role, *p))
    return rows


def test_user_queries_snap_to_the_nearest_contacts(tmp_path):
    rows = _query_rows(7, [6, 0, 3, 5], [1, 2, 4, 7], offset=0.01)
    rows += _query_rows(2, [0, 1, 2, 3], [4, 5, 6, 7], offset=0.0)
    path = write_queries(tmp_path / "q.csv", rows)
    out = queries.read_contact_queries(path, CORNERS, 4)
    assert [q for q, *_ in out] == [2, 7]  # sorted by query id
    q, start, goal, ssnap, gsnap = out[0]
    assert (start, goal) == ([0, 1, 2, 3], [4, 5, 6, 7])
    assert ssnap == gsnap == 0.0
    q, start, goal, ssnap, gsnap = out[1]
    assert start == [0, 3, 5, 6] and goal == [1, 2, 4, 7]  # ascending ids
    assert all(isinstance(i, int) for i in start + goal)
    assert ssnap == pytest.approx(0.01 * np.sqrt(3)) and gsnap == pytest.approx(0.01 * np.sqrt(3))


def test_user_queries_snap_distance_is_the_largest_of_the_grasp(tmp_path):
    rows = _query_rows(0, [0, 1, 2, 3], [4, 5, 6, 7])
    rows[1] = (0, "start", -1.0, -1.0, 1.3)  # corner 1 moved 0.3 along z
    path = write_queries(tmp_path / "q.csv", rows)
    (_, start, _, ssnap, gsnap), = queries.read_contact_queries(path, CORNERS, 4)
    assert start == [0, 1, 2, 3]
    assert ssnap == pytest.approx(0.3) and gsnap == 0.0


def test_user_queries_other_grasp_size(tmp_path):
    rows = _query_rows(0, [0, 1, 2], [5, 6, 7])
    path = write_queries(tmp_path / "q.csv", rows)
    assert queries.read_contact_queries(path, CORNERS, 3) == [(0, [0, 1, 2], [5, 6, 7], 0.0, 0.0)]


def test_user_queries_header_only_is_no_query(tmp_path):
    path = write_queries(tmp_path / "q.csv", [])
    assert queries.read_contact_queries(path, CORNERS, 4) == []


def _bad_files(tmp_path):
    good = _query_rows(0, [0, 1, 2, 3], [4, 5, 6, 7])
    cases = {
        "missing column": (write_queries(tmp_path / "a.csv", [r[:4] for r in good],
                                          header="query,role,x,y"), "needs columns"),
        "three start points": (write_queries(tmp_path / "b.csv", good[1:]),
                               "query 0 needs 4 start points, got 3"),
        "five goal points": (write_queries(tmp_path / "c.csv", good + [good[-1]]),
                             "query 0 needs 4 goal points, got 5"),
        "unknown role": (write_queries(tmp_path / "d.csv",
                                        [(0, "Start", *r[2:]) if r[1] == "start" else r
                                         for r in good]),
                         "needs 4 start points, got 0"),
        "two points, one contact": (write_queries(tmp_path / "e.csv",
                                                   _query_rows(0, [0, 0, 2, 3], [4, 5, 6, 7])),
                                    "two start points snap to one contact"),
        "NaN coordinate": (write_queries(tmp_path / "f.csv",
                                          [(0, "start", "nan", 0, 0)] + good[1:]),
                           "non-finite coordinates"),
        "inf coordinate": (write_queries(tmp_path / "g.csv",
                                          good[:-1] + [(0, "goal", 1, "inf", 1)]),
                           "non-finite coordinates"),
        "text coordinate": (write_queries(tmp_path / "h.csv",
                                           [(0, "start", "abc", 0, 0)] + good[1:]),
                            "coordinates must be numbers"),
        "text query id": (write_queries(tmp_path / "i.csv",
                                         [("a",) + tuple(r[1:]) for r in good]),
                          "query ids must be integers"),
        "missing query id": (write_queries(tmp_path / "j.csv",
                                            [("",) + tuple(r[1:]) for r in good]),
                             "query ids must be integers"),
        "empty file": (str(tmp_path / "k.csv"), "unreadable query file"),
        "no such file": (str(tmp_path / "nowhere.csv"), "unreadable query file"),
    }
    open(tmp_path / "k.csv", "w").close()
    return cases


CASES = ["missing column", "three start points", "five goal points", "unknown role",
         "two points, one contact", "NaN coordinate", "inf coordinate", "text coordinate",
         "text query id", "missing query id", "empty file", "no such file"]


@pytest.mark.parametrize("case", CASES)
def test_user_queries_errors_name_the_file_and_the_problem(tmp_path, case):
    path, message = _bad_files(tmp_path)[case]
    with pytest.raises(ValueError) as info:
        queries.read_contact_queries(path, CORNERS, 4)
    text = str(info.value)
    assert text.startswith(f"{path}: "), text
    assert message in text
    assert "\n" not in text
