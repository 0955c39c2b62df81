"""harness.Progress: a tqdm bar on a terminal, nothing at all otherwise."""

import io

from cdpr_drake.simulation.harness import Progress


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_terminal_gets_the_bar_with_its_rate_and_time_left():
    stream = Terminal()
    bar = Progress(10.0, "E4", stream)
    for value in (2.5, 5.0, 12.0):  # past the end is the end
        bar.update(value)
    bar.close()
    text = stream.getvalue()
    assert "E4" in text and "100%" in text
    assert "10.00/10.00 s simulated" in text
    assert "s sim/s" in text  # the rate: simulated seconds per wall second
    assert text.endswith("\n")


def test_anything_but_a_terminal_gets_nothing():
    stream = io.StringIO()  # a pipe, a log file, a worker's stderr
    bar = Progress(10.0, "E4", stream)
    bar.update(5.0)
    bar.close()
    assert stream.getvalue() == ""


def test_a_total_of_zero_or_infinity_counts_without_a_bar():
    for total in (0.0, float("inf")):
        stream = Terminal()
        bar = Progress(total, "tracking", stream)
        bar.update(3.0)
        bar.close()
        assert "3.00 s simulated" in stream.getvalue()
