"""``auvtrack reproduce``'s progress: a line per finished run, one status line while runs go on."""

import io

from auvtrack.apps.reproduce import _Status


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_on_a_terminal_the_status_is_one_line_rewritten_in_place(monkeypatch):
    stream = _Terminal()
    status = _Status(stream, total=23, start=0.0)
    clock = iter(range(100, 200))
    monkeypatch.setattr("auvtrack.apps.reproduce.time.perf_counter", lambda: next(clock))
    for _ in range(30):
        status.waiting(0)
    status.line("  [ 1/23] line_anitsmc_paper")
    status.waiting(1)
    status.clear()
    text = stream.getvalue()
    assert text.count("\n") == 1                                   # only the finished run's line
    assert text.count("\r") == 30 + 1 + 1 + 1                       # each status rewritten, cleared twice
    assert "1/23 runs done" in text and "waiting for" not in text


def test_in_a_log_the_status_is_a_short_line_once_a_minute(monkeypatch):
    stream = io.StringIO()
    now = [0.0]
    monkeypatch.setattr("auvtrack.apps.reproduce.time.perf_counter", lambda: now[0])
    status = _Status(stream, total=23, start=0.0)
    for second in range(1, 181):                                   # three minutes of waiting, polled each second
        now[0] = float(second)
        status.waiting(0)
    lines = stream.getvalue().splitlines()
    assert lines == [f"  ... {s} s, 0/23 runs done" for s in (60, 120, 180)]
    assert "\r" not in stream.getvalue()
