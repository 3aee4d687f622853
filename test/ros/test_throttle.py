"""msfi_ros/throttle.py: the targets/tle callback's log gate (one line a second per kind, what it
held back counted into the next line)."""
from msfi_ros.throttle import Throttle, held_note


class _Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_one_line_a_period_per_key_and_the_held_back_items_counted_into_the_next():
    clock = _Clock()
    gate = Throttle(1.0, clock=clock)
    assert gate.due("rejected", 3) == 0               # the first line is due, nothing held back
    assert gate.due("accepted", 1) == 0               # another kind has its own period
    clock.t += 0.4
    assert gate.due("rejected", 2) is None
    clock.t += 0.5
    assert gate.due("rejected", 4) is None            # 0.9 s after the line: still held
    assert gate.due("accepted", 1) is None
    clock.t += 0.1
    assert gate.due("rejected", 1) == 6               # 1.0 s: due, and says the 2 + 4 held back
    assert gate.due("rejected", 1) is None
    clock.t += 5.0
    assert gate.due("rejected", 1) == 1
    assert gate.due("accepted", 2) == 1


def test_the_held_note():
    assert held_note(0, "rejected") == ""
    assert held_note(7, "rejected") == " (+7 rejected since the last line)"
