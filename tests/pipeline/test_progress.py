"""Progress reports of long jobs (regrasp.pipeline.progress): lines in a log, a bar on a terminal."""

import io
import re

from regrasp.pipeline.progress import Progress


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_a_log_gets_a_line_every_few_seconds_with_share_rate_and_time_left():
    out, clock = io.StringIO(), Clock()
    with Progress("graph", 1000, "subsets", stream=out, every=5.0, clock=clock) as p:
        for step in range(1, 21):
            clock.t = step * 1.0  # 50 subsets a second
            p.update(50 * step)
    lines = out.getvalue().splitlines()
    # at 5, 10, 15 and 20 s, then the final report and the total time
    assert len(lines) == 6, lines
    assert lines[0] == "graph: 25.0 % (250 of 1 k subsets), 50/s, 15.0 s left"
    assert lines[2].startswith("graph: 75.0 %") and "5.0 s left" in lines[2]
    assert lines[-2].startswith("graph: 100.0 %") and lines[-1] == "graph: done in 20.0 s"


def test_a_terminal_gets_one_bar_redrawn_in_place():
    class Tty(io.StringIO):
        def isatty(self):
            return True

    out, clock = Tty(), Clock()
    p = Progress("slides", 200, "paths", stream=out, clock=clock)
    for step in range(1, 11):
        clock.t = step * 0.5
        p.update(20 * step)
    p.close()
    text = out.getvalue()
    assert text.count("\n") == 1 and text.endswith("\n")  # one line, redrawn with \r
    frames = text.split("\r")[1:]
    assert len(frames) == 11
    assert re.match(r"\[#{30}\] slides: 100\.0 %", frames[-1])
    assert re.match(r"\[#{15}\.{15}\] slides: 50\.0 %", frames[4])


def test_the_total_may_come_with_the_first_update_and_an_empty_loop_reports_once():
    out, clock = io.StringIO(), Clock()
    with Progress("graph", 0, stream=out, clock=clock) as p:
        clock.t = 6.0
        p.update(3, total=12)
    assert out.getvalue().splitlines()[0].startswith("graph: 25.0 % (3 of 12)")
    out = io.StringIO()
    Progress("x", 0, stream=out, clock=Clock()).close()
    assert out.getvalue().startswith("x: 100.0 % (0 of 0)")
