"""The report's chapter 3 figures (and Figs 2.8, 2.9) drawn from one run's log.

:func:`write_figures` writes one PNG per figure kind of :data:`FIGURE_FILES`
(or SVG or PDF files of the same names, :data:`FORMATS`) into a directory
and returns ``{kind: path}``. Kinds and file names are stable (the run
protocol links them); :data:`REPORT_FIGURES` says which report figures each
kind reproduces. :func:`write_attitude_error_comparison` draws the attitude
error of two runs on one plot (:data:`COMPARISON_FILE`, for a scenario that
names ``scenario.compare_with``).

Every time plot marks the trigger changes (``result.switch_times``) with a
dotted vertical line and a numbered tag; the key below the plot gives each
number's time and event note. Figures are built with the object-oriented
API on an Agg canvas: nothing is registered with pyplot, nothing needs a
display, and each figure is released as soon as it is saved.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from mpl_toolkits.mplot3d.art3d import Line3DCollection

from saros_drake.kinematics import finite_number
from saros_drake.signals import COMPARISON, figure_inputs

#: Figure kind -> file name, in the order they are written.
FIGURE_FILES = {
    "roll": "roll.png",
    "pitch": "pitch.png",
    "yaw": "yaw.png",
    "actuator_torque": "actuator_torque.png",
    "robot_torque_on_satellite": "robot_torque_on_satellite.png",
    "robot_torque_on_satellite_3d": "robot_torque_on_satellite_3d.png",
    "triggers": "triggers.png",
    "joint_positions": "joint_positions.png",
    "joint_velocities": "joint_velocities.png",
    "joint_accelerations": "joint_accelerations.png",
    "distance_error": "distance_error.png",
    "ensemble_inertia": "ensemble_inertia.png",
    "ensemble_com_3d": "ensemble_com_3d.png",
}

#: The attitude error of a run and of the scenario it is compared with.
COMPARISON_FILE = f"{COMPARISON}.png"
#: What the comparison reads from each log.
COMPARISON_SIGNALS = figure_inputs([COMPARISON])

#: Figure kind -> the report figures it reproduces, as (figure number,
#: scenario that plays that figure's simulation, or None for chapter 2).
REPORT_FIGURES = {
    "roll": (
        ("3.1", "simulation1"),
        ("3.6", "simulation2"),
        ("3.12", "simulation3"),
        ("3.21", "simulation4"),
        ("3.32", "simulation5"),
    ),
    "pitch": (
        ("3.2", "simulation1"),
        ("3.7", "simulation2"),
        ("3.13", "simulation3"),
        ("3.22", "simulation4"),
        ("3.33", "simulation5"),
    ),
    "yaw": (
        ("3.3", "simulation1"),
        ("3.8", "simulation2"),
        ("3.14", "simulation3"),
        ("3.23", "simulation4"),
        ("3.34", "simulation5"),
    ),
    "actuator_torque": (("3.4", "simulation1"), ("3.9", "simulation2"), ("3.15", "simulation3")),
    "robot_torque_on_satellite": (
        ("2.9", None),
        ("3.5", "simulation1"),
        ("3.19", "simulation3"),
        ("3.25", "simulation4"),
        ("3.26", "simulation4"),
    ),
    "robot_torque_on_satellite_3d": (("2.8", None),),
    "triggers": (
        ("3.10", "simulation2"),
        ("3.11", "simulation3"),
        ("3.20", "simulation4"),
        ("3.29", "simulation5"),
    ),
    "joint_positions": (("3.16", "simulation3"),),
    "joint_velocities": (("3.17", "simulation3"), ("3.28", "simulation4"), ("3.31", "simulation5")),
    "joint_accelerations": (("3.18", "simulation3"),),
    "distance_error": (("3.27", "simulation4"), ("3.30", "simulation5")),
    "ensemble_inertia": (("3.24", "simulation4"),),
    "ensemble_com_3d": (("3.35", "simulation5"),),
}

#: Log signals the figures read, with their width (1 = a (N,) scalar log).
REQUIRED_SIGNALS = figure_inputs(FIGURE_FILES)

#: The formats a figure can be written in: PNG, and vector SVG and PDF for print.
FORMATS = ("png", "svg", "pdf")
#: Resolution of the PNGs (dots per inch): a report page's, a 10 in wide
#: figure is 1500 px. Simulation 5's 13 figures take 1.95 s and 1.9 MB at
#: 150 dpi, 1.77 s and 1.3 MB at the former 110 (best of 3 on 2 cores).
DPI = 150
#: The resolutions accepted (dpi): at 600 a 10 × 7 in figure is already a
#: 100 MB bitmap while it is drawn.
DPI_RANGE = (30, 600)
# zlib level of the PNGs: 1 writes in about a quarter of the default (6)'s
# encoding time for files about 1.3 times larger (plots are mostly flat colour).
PNG_COMPRESSION = 1
WIDE = (10.0, 4.5)  # one panel (in)
TALL = (10.0, 7.0)  # stacked panels (in)
COLOURS = ("tab:red", "tab:green", "tab:blue")
EVENT_COLOUR = "0.35"
JOINT_NAMES = ("θ1 (torsion)", "θ2 (shoulder)", "θ3 (elbow)")
# Below this CoM drift (m) the CoM plot shows the motion relative to the start.
TINY_MOTION = 1e-2
KEY_COLUMNS = 2  # columns of the trigger-change key under a time plot
LENGTH_UNITS = ((1.0, "m"), (1e-3, "mm"), (1e-6, "µm"), (1e-9, "nm"), (1e-12, "pm"))


def write_figures(result, out_dir: Path, *, formats=("png",), dpi: float = DPI) -> dict[str, Path]:
    """Writes every figure kind of :data:`FIGURE_FILES` for ``result``.

    Args:
        result: a :class:`saros_drake.scenarios.ScenarioResult`.
        out_dir: the directory to write into (created if missing).
        formats: the formats each figure is written in (:data:`FORMATS`),
            file names as in :data:`FIGURE_FILES` with each one's suffix.
        dpi: the PNGs' resolution, within :data:`DPI_RANGE`.

    Returns:
        ``{kind: path}`` for every kind, in :data:`FIGURE_FILES` order, in
        the first format; ``{"kind.svg": path}`` and so on for the others.

    Raises:
        ValueError: if the log has fewer than two samples, lacks a signal
            the figures need, or a signal's length differs from ``time``'s;
            for formats or a dpi that are not accepted, naming them.
    """
    formats, dpi = checked_formats(formats), checked_dpi(dpi)
    log = _checked_log(result.log)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    plot = _Plotter(result, log)
    paths = {}
    for kind, file_name in FIGURE_FILES.items():
        paths.update(_save(_DRAW[kind](plot), kind, out_dir / file_name, formats, dpi))
    return paths


def checked_formats(formats) -> tuple[str, ...]:
    """``formats`` (names of :data:`FORMATS`, each once, at least one) as a
    tuple; ValueError naming the first that is not."""
    if isinstance(formats, str) or not all(isinstance(name, str) for name in formats):
        raise ValueError(f"formats must be a list of names of {', '.join(FORMATS)}")
    formats = tuple(formats)
    if not formats:
        raise ValueError(f"formats is empty: name at least one of {', '.join(FORMATS)}")
    for index, name in enumerate(formats):
        if name not in FORMATS:
            raise ValueError(f"format {name!r} is not one of {', '.join(FORMATS)}")
        if name in formats[:index]:
            raise ValueError(f"format {name!r} is named twice")
    return formats


def checked_dpi(dpi) -> float:
    """``dpi`` as a float within :data:`DPI_RANGE`; ValueError (an
    ArgumentTypeError for a non-number) naming it otherwise."""
    value = finite_number(dpi, "dpi")
    low, high = DPI_RANGE
    if not low <= value <= high:
        raise ValueError(f"dpi must be within {low}..{high}, got {value:g}")
    return value


def attitude_error_comparison(log, name: str, other_log, other_name: str) -> Figure:
    """The attitude error (attitude_angles - attitude_command, each 1-2-3
    angle wrapped to [-π, π), in mrad) of two runs, one panel per angle:
    ``name``'s solid, ``other_name``'s dashed, each on its own time axis.

    Raises:
        ValueError: as :func:`write_figures`, for a log that lacks a signal.
    """
    runs = [
        (_checked_log(log, COMPARISON_SIGNALS), name, "-"),
        (_checked_log(other_log, COMPARISON_SIGNALS), other_name, "--"),
    ]
    figure = Figure(figsize=TALL, dpi=DPI, layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(3, 1, sharex=True)
    figure.suptitle(f"attitude error (angle - command): {name} and {other_name}", fontsize=11)
    for checked, label, linestyle in runs:
        error = checked["attitude_angles"] - checked["attitude_command"]
        error_mrad = 1e3 * ((error + np.pi) % (2.0 * np.pi) - np.pi)
        for ax, values, colour in zip(axes, error_mrad.T, COLOURS, strict=True):
            ax.plot(checked["time"], values, color=colour, linestyle=linestyle, label=label)
    for ax, angle in zip(axes, ("roll", "pitch", "yaw"), strict=True):
        ax.set_ylabel(f"{angle} error (mrad)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    return figure


def write_attitude_error_comparison(
    log, name: str, other_log, other_name: str, out_dir: Path, *, formats=("png",), dpi=DPI
) -> dict[str, Path]:
    """Writes :func:`attitude_error_comparison` as :data:`COMPARISON_FILE`
    into ``out_dir``, in each of ``formats`` at ``dpi``; returns label ->
    path as :func:`write_figures` does, the label ``attitude_error_comparison``."""
    formats, dpi = checked_formats(formats), checked_dpi(dpi)
    figure = attitude_error_comparison(log, name, other_log, other_name)
    return _save(figure, "attitude_error_comparison", Path(out_dir) / COMPARISON_FILE, formats, dpi)


def _save(
    figure: Figure, label: str, path: Path, formats: tuple[str, ...], dpi: float
) -> dict[str, Path]:
    """Writes ``figure`` in each format, ``path`` with its suffix; returns
    ``{label: path}`` for the first format, ``{label.suffix: path}`` for
    the others."""
    paths = {}
    for index, suffix in enumerate(formats):
        written = path.with_suffix(f".{suffix}")
        # PIL's options apply to the PNG alone.
        options = {"pil_kwargs": {"compress_level": PNG_COMPRESSION}} if suffix == "png" else {}
        figure.savefig(written, dpi=dpi, **options)
        paths[label if index == 0 else f"{label}.{suffix}"] = written
    figure.clear()  # drop the artists now; the figure is not in pyplot's registry.
    return paths


def _checked_log(log, required=REQUIRED_SIGNALS) -> dict[str, np.ndarray]:
    if "time" not in log:
        raise ValueError("result.log has no 'time' signal")
    time = np.asarray(log["time"], dtype=float)
    if time.ndim != 1 or len(time) < 2:
        raise ValueError(
            f"result.log['time'] has {time.size} sample(s); the figures need a log of "
            "at least 2 samples"
        )
    checked = {"time": time}
    for name, width in required.items():
        if name not in log:
            raise ValueError(f"result.log has no {name!r} signal, which the figures plot")
        values = np.asarray(log[name], dtype=float)
        shape = (len(time),) if width == 1 else (len(time), width)
        if values.shape != shape and values.size == np.prod(shape):
            values = values.reshape(shape)  # (N, 1) scalars
        if values.shape != shape:
            raise ValueError(
                f"result.log[{name!r}] has shape {values.shape}, expected {shape} "
                f"(one row per sample of 'time')"
            )
        checked[name] = values
    return checked


def _limits(lo: float, hi: float, pad: float = 0.05) -> tuple[float, float]:
    """Non-singular axis limits around [lo, hi]."""
    span = hi - lo
    if not span > 1e-12 * max(1.0, abs(lo), abs(hi)):
        half = max(abs(lo), abs(hi), 1.0) * 1e-3 if lo or hi else 1.0
        return lo - half, hi + half
    return lo - pad * span, hi + pad * span


def _tag_rows(times, gap: float) -> list[int]:
    """The row of each (sorted) event tag: the lowest row whose last tag is
    at least ``gap`` earlier, so that tags of close events do not overlap."""
    rows, last_in_row = [], []
    for t in times:
        row = next((i for i, last in enumerate(last_in_row) if t - last >= gap), len(last_in_row))
        if row == len(last_in_row):
            last_in_row.append(t)
        last_in_row[row] = t
        rows.append(row)
    return rows


def _length_unit(extent: float) -> tuple[float, str]:
    for scale, name in LENGTH_UNITS:
        if extent >= scale:
            return scale, name
    return LENGTH_UNITS[1] if extent == 0.0 else LENGTH_UNITS[-1]


class _Plotter:
    """The log, the scenario's name and its trigger changes, plus the shared
    figure scaffolding for time plots and 3-D curves."""

    def __init__(self, result, log):
        self.log = log
        self.t = log["time"]
        scenario = result.config.scenario
        self.name = scenario.name
        t0, t1 = self.t[0], self.t[-1]
        self.events = []  # (number, time, key label)
        switch_times = np.asarray(result.switch_times, dtype=float).ravel()
        for t_switch in switch_times[(switch_times >= t0) & (switch_times <= t1)]:
            notes = [e.note for e in scenario.events if abs(e.time - t_switch) < 1e-9 and e.note]
            number = len(self.events) + 1
            label = f"[{number}] {t_switch:g} s" + (": " + "; ".join(notes) if notes else "")
            self.events.append((number, float(t_switch), label))
        self.tag_rows = _tag_rows([t for _, t, _ in self.events], gap=0.025 * (t1 - t0))

    # -- scaffolding -------------------------------------------------------

    def title(self, figure: Figure, kind: str, what: str) -> None:
        references = REPORT_FIGURES[kind]
        numbers = ", ".join(number for number, _ in references)
        this_run = [number for number, scenario in references if scenario == self.name]
        line = f"report Fig{'s' if len(references) > 1 else ''} {numbers}"
        if this_run:
            line += f" (this scenario: Fig {', '.join(this_run)})"
        figure.suptitle(f"{self.name}: {what}\n{line}", fontsize=11, y=0.995, va="top")

    def time_figure(self, kind: str, what: str, rows: int = 1, size=None):
        """A figure of ``rows`` stacked time axes sharing x, titled; ``size``
        (in) defaults to :data:`WIDE` for one row, :data:`TALL` for more.

        The margins are fixed in inches (title, tag rows, key rows) rather
        than left to constrained layout, which would double the drawing time.
        """
        width, height = size or (TALL if rows > 1 else WIDE)
        figure = Figure(figsize=(width, height), dpi=DPI)
        FigureCanvasAgg(figure)
        top = 0.62 + (0.16 * (max(self.tag_rows) + 1) if self.events else 0.0)
        key_rows = -(-len(self.events) // KEY_COLUMNS)
        bottom = 0.55 + (0.22 + 0.14 * key_rows if self.events else 0.0)
        figure.subplots_adjust(
            left=0.85 / width,
            right=1.0 - 0.25 / width,
            top=1.0 - top / height,
            bottom=bottom / height,
            hspace=0.12,
        )
        axes = figure.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
        self.title(figure, kind, what)
        return figure, axes

    def finish_time_plot(self, figure: Figure, axes) -> Figure:
        """Marks the trigger changes on every axes, tags them on the top one,
        adds their key below, and labels the time axis."""
        xlim = _limits(self.t[0], self.t[-1], pad=0.0)
        for ax in axes:
            ax.grid(True, alpha=0.3)
            ax.set_xlim(*xlim)
            for _, t_switch, _ in self.events:
                ax.axvline(t_switch, color=EVENT_COLOUR, linestyle=":", linewidth=1.0)
        axes[-1].set_xlabel("time (s)")
        if not self.events:
            return figure
        for (number, t_switch, _), row in zip(self.events, self.tag_rows, strict=True):
            axes[0].annotate(
                str(number),
                xy=(t_switch, 1.0),
                xycoords=("data", "axes fraction"),
                xytext=(0, 2 + 11 * row),
                textcoords="offset points",
                ha="center",
                va="bottom",
                fontsize=7,
                color="white",
                bbox={"boxstyle": "round,pad=0.2", "fc": EVENT_COLOUR, "ec": "none"},
                annotation_clip=False,
            )
        handles = [Line2D([], [], color=EVENT_COLOUR, linestyle=":") for _ in self.events]
        figure.legend(
            handles,
            [label for _, _, label in self.events],
            loc="lower center",
            bbox_to_anchor=(0.5, 0.0),
            ncols=min(KEY_COLUMNS, len(self.events)),
            fontsize=7,
            frameon=False,
            title="trigger changes",
            title_fontsize=7,
            borderaxespad=0.3,
        )
        return figure

    def curve_3d(self, kind: str, what: str, xyz: np.ndarray, labels, *, origin=None):
        """A 3-D curve coloured by time, start and end marked, with a
        time colour bar; returns (figure, axes)."""
        figure = Figure(figsize=(8.0, 6.5), dpi=DPI, layout="constrained")
        FigureCanvasAgg(figure)
        ax = figure.add_subplot(projection="3d")
        self.title(figure, kind, what)
        norm = Normalize(*_limits(self.t[0], self.t[-1], pad=0.0))
        segments = np.stack([xyz[:-1], xyz[1:]], axis=1)
        curve = Line3DCollection(segments, cmap="viridis", norm=norm, linewidth=1.5)
        curve.set_array(0.5 * (self.t[:-1] + self.t[1:]))
        ax.add_collection3d(curve)
        ax.scatter(*xyz[0], color="tab:green", s=30, depthshade=False, label="start")
        ax.scatter(*xyz[-1], color="tab:red", marker="s", s=30, depthshade=False, label="end")
        if origin is not None:
            ax.scatter(*origin, color="black", marker="+", s=60, depthshade=False, label="origin")
        points = xyz if origin is None else np.vstack([xyz, origin])
        for index, setter in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
            setter(*_limits(points[:, index].min(), points[:, index].max()))
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])
        ax.set_zlabel(labels[2])
        ax.legend(loc="upper left", fontsize=8)
        figure.colorbar(curve, ax=ax, shrink=0.7, pad=0.1, label="time (s)")
        return figure, ax

    # -- figures -----------------------------------------------------------

    def attitude(self, index: int) -> Figure:
        kind = ("roll", "pitch", "yaw")[index]
        figure, (ax,) = self.time_figure(kind, f"{kind} angle and its command (1-2-3 angles)")
        ax.plot(self.t, np.degrees(self.log["attitude_angles"][:, index]), label=kind)
        ax.plot(
            self.t,
            np.degrees(self.log["attitude_command"][:, index]),
            color="black",
            linestyle="--",
            linewidth=1.0,
            label=f"{kind} command",
        )
        ax.set_ylabel(f"{kind} (deg)")
        ax.legend(loc="best", fontsize=8)
        return self.finish_time_plot(figure, [ax])

    def actuator_torque(self) -> Figure:
        figure, (ax,) = self.time_figure("actuator_torque", "attitude actuator torque, in S")
        for axis, colour, values in zip("xyz", COLOURS, self.log["actuator_torque"].T, strict=True):
            ax.plot(self.t, values, color=colour, label=f"τ{axis}")
        ax.set_ylabel("torque (N·m)")
        ax.legend(loc="best", fontsize=8)
        return self.finish_time_plot(figure, [ax])

    def robot_torque(self) -> Figure:
        figure, axes = self.time_figure(
            "robot_torque_on_satellite", "torque of the arm on the satellite, in S, per axis", 3
        )
        for ax, axis, colour, values in zip(
            axes, "xyz", COLOURS, self.log["robot_torque_on_satellite"].T, strict=True
        ):
            ax.plot(self.t, values, color=colour)
            ax.set_ylabel(f"τ{axis} (N·m)")
        return self.finish_time_plot(figure, axes)

    def robot_torque_3d(self) -> Figure:
        torque = self.log["robot_torque_on_satellite"]
        peak = float(np.max(np.linalg.norm(torque, axis=1)))
        figure, _ = self.curve_3d(
            "robot_torque_on_satellite_3d",
            f"tip of the arm's torque on the satellite, in S (max |τ| = {peak:.3g} N·m)",
            torque,
            ("τx (N·m)", "τy (N·m)", "τz (N·m)"),
            origin=np.zeros(3),
        )
        return figure

    def triggers(self) -> Figure:
        figure, axes = self.time_figure(
            "triggers", "propulsion (satellite control) and robot triggers", 2, size=(10.0, 5.5)
        )
        for ax, name, label, colour in zip(
            axes,
            ("satellite_control_enable", "robot_enable"),
            ("propulsion", "robot"),
            ("tab:blue", "tab:orange"),
            strict=True,
        ):
            values = self.log[name]
            ax.step(self.t, values, where="post", color=colour)
            ax.fill_between(self.t, values, step="post", color=colour, alpha=0.25)
            ax.set_ylim(-0.15, 1.15)
            ax.set_yticks([0.0, 1.0], ["off (0)", "on (1)"])
            ax.set_ylabel(f"{label} trigger")
        return self.finish_time_plot(figure, axes)

    def joints(self, kind: str, quantity: str, unit: str) -> Figure:
        figure, (ax,) = self.time_figure(
            kind, f"joint {quantity}: measured (solid), ruckig's desired (dashed)"
        )
        measured, desired = self.log[kind], self.log[f"desired_{kind}"]
        for index, (name, colour) in enumerate(zip(JOINT_NAMES, COLOURS, strict=True)):
            ax.plot(self.t, measured[:, index], color=colour, label=name)
            ax.plot(
                self.t,
                desired[:, index],
                color=colour,
                linestyle="--",
                linewidth=1.0,
                alpha=0.8,
                label=f"{name.split()[0]} desired",
            )
        ax.set_ylabel(f"joint {quantity} ({unit})")
        ax.legend(loc="best", fontsize=8, ncols=3)
        return self.finish_time_plot(figure, [ax])

    def distance_error(self) -> Figure:
        error = self.log["distance_error"]
        final = error[-1]
        positive = error > 0.0
        rows = 2 if positive.any() else 1
        figure, axes = self.time_figure(
            "distance_error",
            f"end-effector distance to the target (final {final:.3g} m)"
            + (": linear (top) and log (bottom) scale" if rows == 2 else ""),
            rows,
        )
        reach = self.log["reach_error"]
        unreachable = self.log["target_reachable"]
        for row, ax in enumerate(axes):
            log_scale = row == 1
            y = np.where(positive, error, np.nan) if log_scale else error
            ax.plot(self.t, y, color="tab:purple", label="distance to the target")
            if np.any(np.abs(reach - error) > 1e-9):
                r = np.where(reach > 0.0, reach, np.nan) if log_scale else reach
                ax.plot(
                    self.t,
                    r,
                    color="tab:gray",
                    linestyle="--",
                    linewidth=1.0,
                    label="distance to the closest reachable point",
                )
            if np.any(unreachable < 0.5):
                ax.fill_between(
                    self.t,
                    0,
                    1,
                    where=unreachable < 0.5,
                    step="post",
                    transform=ax.get_xaxis_transform(),
                    color="tab:orange",
                    alpha=0.12,
                    label="target outside the workspace",
                )
            if log_scale:
                ax.set_yscale("log")
                ax.set_ylabel("distance (m, log)")
            else:
                ax.set_ylabel("distance (m)")
        axes[0].legend(loc="best", fontsize=8)
        return self.finish_time_plot(figure, axes)

    def ensemble_inertia(self) -> Figure:
        figure, (ax,) = self.time_figure(
            "ensemble_inertia",
            "diagonal Ixx, Iyy, Izz of the ensemble inertia about its CoM, in S",
        )
        inertia = self.log["ensemble_inertia_S"]
        for name, colour, column in zip(("Ixx", "Iyy", "Izz"), COLOURS, (0, 4, 8), strict=True):
            ax.plot(self.t, inertia[:, column], color=colour, label=name)
        ax.set_ylabel("moment of inertia (kg·m²)")
        ax.legend(loc="best", fontsize=8)
        return self.finish_time_plot(figure, [ax])

    def ensemble_com_3d(self) -> Figure:
        com = self.log["ensemble_com_W"]
        delta = com - com[0]
        drift = float(np.max(np.linalg.norm(delta, axis=1)))
        start = ", ".join(f"{x:.6g}" for x in com[0])
        if drift < TINY_MOTION:
            scale, unit = _length_unit(drift)
            fixed = f"fixed within {drift:.2g} m" if drift > 0.0 else "fixed (no change logged)"
            what = (
                f"ensemble CoM in W, {fixed}\n(shown relative to its start ({start}) m, in {unit})"
            )
            xyz, labels = delta / scale, [f"Δ{axis}_W ({unit})" for axis in "xyz"]
        else:
            what = f"ensemble CoM in W (moves {drift:.3g} m from its start)"
            xyz, labels = com, [f"{axis}_W (m)" for axis in "xyz"]
        figure, _ = self.curve_3d("ensemble_com_3d", what, xyz, labels)
        return figure


_DRAW: dict[str, Callable[[_Plotter], Figure]] = {
    "roll": lambda plot: plot.attitude(0),
    "pitch": lambda plot: plot.attitude(1),
    "yaw": lambda plot: plot.attitude(2),
    "actuator_torque": _Plotter.actuator_torque,
    "robot_torque_on_satellite": _Plotter.robot_torque,
    "robot_torque_on_satellite_3d": _Plotter.robot_torque_3d,
    "triggers": _Plotter.triggers,
    "joint_positions": lambda plot: plot.joints("joint_positions", "positions", "rad"),
    "joint_velocities": lambda plot: plot.joints("joint_velocities", "velocities", "rad/s"),
    "joint_accelerations": lambda plot: plot.joints(
        "joint_accelerations", "accelerations", "rad/s²"
    ),
    "distance_error": _Plotter.distance_error,
    "ensemble_inertia": _Plotter.ensemble_inertia,
    "ensemble_com_3d": _Plotter.ensemble_com_3d,
}
