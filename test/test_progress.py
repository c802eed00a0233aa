"""The CLI stages' progress bars: items pass through in order, and no bar is drawn where stderr is
not a terminal (a log file, a pipe, these tests), so the stages' output stays their log lines."""
import io
import sys

from nao_cpg.progress import bar, tracked


def test_tracked_items_pass_through_in_order_and_no_bar_is_drawn_off_a_terminal(monkeypatch):
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    assert list(tracked(iter([3, 1, 2]), 3, "walks")) == [3, 1, 2]
    with bar(4, "GA generations") as b:
        b.update(2)
        assert b.disable  # not a terminal: not drawn
    assert sys.stderr.getvalue() == ""


def test_on_a_terminal_the_bar_is_drawn(monkeypatch):
    class Terminal(io.StringIO):
        def isatty(self):
            return True
    monkeypatch.setattr(sys, "stderr", Terminal())
    with bar(2, "push walks") as b:
        b.update(2)
        assert b.n == 2
    assert "push walks" in sys.stderr.getvalue()
