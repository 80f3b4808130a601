"""One sequence window: where a sequence number stands against its stream's newest.

Both ends of the link classify what they receive with it: the receiver
(``receiver.judge``: a window of 64, against replay) and the facility
emulator (its chaser stream's statistics: a window of 4096). A window is
two integers, the newest sequence number and a bit mask of the ``size``
numbers up to it (bit i set: newest − i arrived), so it costs nothing to
copy, as a Drake abstract state is at every update. Sequence numbers are
compared modulo 2^32 (``wire.sequence_delta``).
"""

from saros_drake.hil.wire import sequence_delta


def locate(newest: int | None, sequence: int, size: int) -> tuple[str, int]:
    """Where ``sequence`` stands against ``newest`` in a window of ``size``.

    Returns one of:
        ("first", 0): there is no newest yet;
        ("ahead", n): the n-th number after the newest, 1 <= n <= size;
        ("behind", age): age numbers before it, 0 <= age < size (``arrived``
            says whether it came before);
        ("jump", delta): further ahead or behind than the window, delta =
            sequence − newest in [−2^31, 2^31).
    """
    if newest is None:
        return "first", 0
    delta = sequence_delta(sequence, newest)
    if 0 < delta <= size:
        return "ahead", delta
    if -size < delta <= 0:
        return "behind", -delta
    return "jump", delta


def arrived(seen: int, age: int) -> bool:
    """Whether the number ``age`` before the newest is marked in ``seen``."""
    return bool(seen >> age & 1)


def mark(seen: int, age: int) -> int:
    """``seen`` with the number ``age`` before the newest marked."""
    return seen | 1 << age


def advance(seen: int, ahead: int, size: int) -> int:
    """``seen`` after the newest moved ``ahead`` numbers on (the new newest
    marked; numbers that leave the window forgotten)."""
    if ahead >= size:  # no shift of a huge jump's length: all have left
        return 1
    return ((seen << ahead) | 1) & full(size)


def full(size: int) -> int:
    """A window in which every number counts as arrived (a stream's start,
    when the numbers before it belong to no stream we know)."""
    return (1 << size) - 1
