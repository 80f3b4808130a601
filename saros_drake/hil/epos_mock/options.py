"""What one run of the facility emulator is told: ``MockOptions`` and the target script.

``MockOptions`` is what ``saros epos-mock``'s command line parses into
(``cli.options_from_args``) and what ``run_mock`` runs; ``validate`` names
the option of a value it cannot use.

Target script (``--target-script``): CSV rows ``time,x,y,z`` (s, m; ``#``
comments and one header line allowed), or YAML (``.yaml``/``.yml``): a list
of ``[time, x, y, z]`` rows or of ``{time:, x:, y:, z:}`` mappings,
optionally under a top-level ``waypoints:`` key. Times strictly increasing,
values finite. p_FT is interpolated linearly in run time (a target state's
send time since the first valid chaser state arrived, as for ``--move``)
and held constant before the first and after the last row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

Address = tuple[str, int]

#: Largest --rate accepted (Hz).
MAX_RATE = 10000.0


@dataclass(frozen=True)
class TargetScript:
    """Scripted target motion: p_FT(t) by linear interpolation, held at the ends."""

    times: tuple[float, ...]  # s from the first chaser state, strictly increasing
    points: tuple[tuple[float, float, float], ...]  # m, p_FT in F, one per time

    def __post_init__(self):
        times = tuple(float(t) for t in self.times)
        points = tuple(tuple(float(x) for x in p) for p in self.points)
        if not times:
            raise ValueError("a target script needs at least one row")
        if len(points) != len(times) or any(len(p) != 3 for p in points):
            raise ValueError("a target script needs one (x, y, z) point per time")
        if not all(math.isfinite(v) for v in (*times, *(x for p in points for x in p))):
            raise ValueError("a target script must hold finite numbers only")
        if any(b <= a for a, b in zip(times, times[1:], strict=False)):
            raise ValueError("target script times must be strictly increasing")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "_xyz", np.array(points))

    def at(self, t: float) -> np.ndarray:
        """p_FT (m) at script time ``t`` (s; -inf: the first row)."""
        return np.array([np.interp(t, self.times, self._xyz[:, i]) for i in range(3)])

    @classmethod
    def load(cls, path: str | Path) -> TargetScript:
        """Reads a CSV (time,x,y,z) or YAML (.yaml/.yml) script; ValueError if bad."""
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as error:
            raise ValueError(error.strerror or str(error)) from None
        if path.suffix.lower() in (".yaml", ".yml"):
            rows = _yaml_rows(text)
        else:
            rows = _csv_rows(text)
        return cls(tuple(r[0] for r in rows), tuple(tuple(r[1:]) for r in rows))


def _csv_rows(text: str) -> list[list[float]]:
    rows = []
    lines = [(n, line.strip()) for n, line in enumerate(text.splitlines(), 1)]
    lines = [(n, line) for n, line in lines if line and not line.startswith("#")]
    for index, (number, line) in enumerate(lines):
        cells = [c.strip() for c in line.split(",")]
        try:
            values = [float(c) for c in cells]
        except ValueError:
            if index == 0:
                continue  # a header line
            raise ValueError(f"line {number}: expected numbers time,x,y,z, got {line!r}") from None
        if len(values) != 4:
            raise ValueError(f"line {number}: expected 4 values time,x,y,z, got {len(values)}")
        rows.append(values)
    return rows


def _yaml_rows(text: str) -> list[list[float]]:
    import yaml  # PyYAML comes with drake; imported only for YAML scripts

    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ValueError(f"not valid YAML ({str(error).splitlines()[0]})") from None
    if isinstance(data, dict) and "waypoints" in data:
        data = data["waypoints"]
    if not isinstance(data, list):
        raise ValueError("expected a list of [time, x, y, z] rows (or a 'waypoints:' list)")
    rows = []
    for number, row in enumerate(data, 1):
        if isinstance(row, dict):
            row = [row.get(key) for key in ("time", "x", "y", "z")]
        try:
            values = [float(v) for v in row]
        except (TypeError, ValueError):
            raise ValueError(f"row {number}: expected numbers time, x, y, z, got {row!r}") from None
        if len(values) != 4:
            raise ValueError(f"row {number}: expected 4 values time, x, y, z, got {len(values)}")
        rows.append(values)
    return rows


def default_target() -> tuple[float, float, float]:
    return (1.8, 0.0, 1.5)


def default_listen() -> Address:
    return ("127.0.0.1", 25000)


@dataclass
class MockOptions:
    """What ``main`` parses from the command line; ``run_mock`` runs it.

    Fault periods of 0 mean "off"; otherwise every Nth target state (N ≥ 1).
    """

    listen: Address = field(default_factory=default_listen)  # bound; port 0: any free
    reply: Address | None = None  # None: the sender of the first valid chaser state
    rate: float = 50.0  # Hz, target states produced per second
    target: tuple[float, float, float] = field(default_factory=default_target)  # m, p_FT in F
    target_script: TargetScript | None = None  # replaces ``target`` when set
    max_speed: float = 0.5  # m/s, robot translation speed limit
    max_acceleration: float = 1.0  # m/s², robot translation acceleration limit
    max_angular_speed: float = 0.5  # rad/s, robot rotation speed limit
    latency: float = 0.0  # s, from receiving a chaser state to the robot tracking it
    log: Path | None = None  # CSV (LOG_COLUMNS); None: no log
    duration: float | None = None  # s; None: until stopped
    quiet: bool = False  # no messages on stderr (the statistics still go to stdout)
    key: bytes | None = None  # --key-file: sign and check every datagram (saros_drake.hil.auth)
    drop: int = 0
    corrupt: int = 0
    duplicate: int = 0
    reorder: int = 0
    delay_every: int = 0  # --delay N:SECONDS, N
    delay_seconds: float = 0.0  # --delay N:SECONDS, SECONDS
    silent_after: float | None = None  # s after the first chaser state, the silent window's start
    silent_for: float | None = None  # s, its length; None: until the end
    #: --move AFTER:VX,VY,VZ:FOR: (AFTER s, (VX, VY, VZ) m/s, FOR s), or None.
    move: tuple[float, tuple[float, float, float], float] | None = None

    def validate(self) -> None:
        """Raises ValueError, naming the option, for a value ``run_mock`` cannot use."""

        def positive(name, value):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"--{name}: must be a finite number > 0, got {value!r}")

        for name in ("max_speed", "max_acceleration", "max_angular_speed"):
            positive(name.replace("_", "-"), getattr(self, name))
        if not (math.isfinite(self.rate) and 0.0 < self.rate <= MAX_RATE):
            raise ValueError(f"--rate: must be in (0, {MAX_RATE:g}] Hz, got {self.rate!r}")
        if not (math.isfinite(self.latency) and self.latency >= 0.0):
            raise ValueError(f"--latency: must be a finite number >= 0, got {self.latency!r}")
        if self.duration is not None:
            positive("duration", self.duration)
        if len(self.target) != 3 or not all(math.isfinite(x) for x in self.target):
            raise ValueError(f"--target: expected 3 finite numbers, got {self.target!r}")
        for name in ("drop", "corrupt", "duplicate", "reorder", "delay_every"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(
                    f"--{name.split('_')[0]}: N must be an integer >= 1, got {value!r}"
                )
        if not (math.isfinite(self.delay_seconds) and self.delay_seconds >= 0.0):
            raise ValueError(f"--delay: SECONDS must be >= 0, got {self.delay_seconds!r}")
        if self.silent_after is not None and not (
            math.isfinite(self.silent_after) and self.silent_after >= 0.0
        ):
            raise ValueError(f"--silent-after: must be >= 0, got {self.silent_after!r}")
        if self.silent_for is not None:
            if self.silent_after is None:
                raise ValueError("--silent-for: needs --silent-after")
            positive("silent-for", self.silent_for)
        if self.move is not None:
            if self.target_script is not None:
                raise ValueError("--move: moves --target, not a --target-script")
            after, velocity, duration = self.move
            values = (after, *velocity, duration)
            if len(velocity) != 3 or not all(math.isfinite(x) for x in values):
                raise ValueError(f"--move: expected finite AFTER:VX,VY,VZ:FOR, got {self.move!r}")
            if after < 0.0 or duration <= 0.0:
                raise ValueError(f"--move: needs AFTER >= 0 and FOR > 0 s, got {self.move!r}")
