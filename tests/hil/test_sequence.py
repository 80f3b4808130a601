"""The one sequence window both ends of the link use, at its edges."""

from saros_drake.hil.sequence import advance, arrived, full, locate, mark


def test_locate_in_and_beyond_the_window_across_the_wrap():
    assert locate(None, 7, 64) == ("first", 0)
    newest = 2**32 - 2
    assert locate(newest, 2**32 - 1, 64) == ("ahead", 1)
    assert locate(newest, 62, 64) == ("ahead", 64)  # the wrap: 2^32 − 2 + 64
    assert locate(newest, 63, 64) == ("jump", 65)
    assert locate(newest, newest, 64) == ("behind", 0)
    assert locate(newest, newest - 63, 64) == ("behind", 63)
    assert locate(newest, newest - 64, 64) == ("jump", -64)
    assert locate(0, 2**31, 64) == ("jump", -(2**31))


def test_marks_and_advances_without_growing():
    seen = 1
    seen = advance(seen, 3, 8)  # newest moved 3 on: 1 and 2 before it not (yet) here
    assert [arrived(seen, age) for age in range(4)] == [True, False, False, True]
    seen = mark(seen, 2)
    assert arrived(seen, 2)
    # 7 on: the old newest is 7 back, the numbers 2 and 3 before it left the window.
    assert advance(seen, 7, 8) == 0b10000001
    assert advance(seen, 2**31 - 1, 4096) == 1  # a huge jump: no huge shift
    assert full(64).bit_length() == 64
