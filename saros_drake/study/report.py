"""What a study's table says: the Pareto-optimal runs, ``pareto.png`` and
``study.md`` (each Pareto-optimal run with the command that reproduces it)."""

import itertools
import math
import shlex
from pathlib import Path

import numpy as np

from saros_drake.study.spec import StudySpec
from saros_drake.study.store import finite
from saros_drake.study.worker import OK

PARETO_PNG = "pareto.png"
STUDY_MD = "study.md"


def pareto_mask(values: np.ndarray) -> np.ndarray:
    """Which rows of ``values`` (runs × objectives, all minimized) no other
    row dominates (at most as large in every objective, smaller in one)."""
    values = np.asarray(values, dtype=float)
    count = len(values)
    mask = np.ones(count, dtype=bool)
    for i in range(count):
        at_most = np.all(values <= values[i], axis=1)
        smaller = np.any(values < values[i], axis=1)
        if np.any(at_most & smaller):
            mask[i] = False
    return mask


def feasible_rows(spec: StudySpec, rows: list[dict]) -> list[dict]:
    """Runs that finished, passed every criterion (the constraints) and
    have a finite value of every objective."""
    return [
        row
        for row in rows
        if row.get("status") == OK
        and row.get("passed") is True
        and all(finite(row.get(objective.name)) for objective in spec.objectives)
    ]


def pareto_rows(spec: StudySpec, rows: list[dict]) -> list[dict]:
    """The feasible runs no feasible run dominates, by run id."""
    feasible = feasible_rows(spec, rows)
    if not feasible:
        return []
    values = np.array([[row[o.name] for o in spec.objectives] for row in feasible])
    return [row for row, keep in zip(feasible, pareto_mask(values), strict=True) if keep]


def write_pareto_png(spec: StudySpec, rows: list[dict], path: Path, *, dpi: float = 150) -> Path:
    """Each pair of objectives: the runs' values, those non-dominated in that
    pair in colour (and joined as the front), dominated ones grey, runs that
    fail a criterion as grey crosses. One objective: its values by run."""
    # A Figure of its own, not pyplot's: the caller's backend (a notebook's
    # inline plots) stays as it was.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    names = [objective.name for objective in spec.objectives]
    labels = [_axis_label(objective) for objective in spec.objectives]
    finished = [row for row in rows if row.get("status") == OK]
    feasible = feasible_rows(spec, rows)
    infeasible = [row for row in finished if row not in feasible]
    pairs = list(itertools.combinations(range(len(names)), 2)) or [(0, None)]
    columns = min(3, len(pairs))
    lines = math.ceil(len(pairs) / columns)
    figure = Figure(figsize=(4.2 * columns, 3.6 * lines))
    FigureCanvasAgg(figure)
    axes = figure.subplots(lines, columns, squeeze=False)
    values_of = {name: [row[name] for row in finished if finite(row.get(name))] for name in names}
    for axis, (i, j) in zip(axes.flat, pairs, strict=False):
        if j is None:
            x = [row["run_id"] for row in feasible]
            y = [row[names[i]] for row in feasible]
            axis.plot(x, y, "o", color="tab:blue", ms=4)
            axis.set_xlabel("run")
            axis.set_ylabel(labels[i])
            continue
        bad = [
            (row[names[i]], row[names[j]])
            for row in infeasible
            if finite(row.get(names[i])) and finite(row.get(names[j]))
        ]
        if bad:
            axis.plot(*zip(*bad, strict=True), "x", color="0.75", ms=4, label="criteria failed")
        if feasible:
            values = np.array([[row[names[i]], row[names[j]]] for row in feasible])
            front = pareto_mask(values)
            axis.plot(
                values[~front, 0], values[~front, 1], "o", color="0.7", ms=4, label="dominated"
            )
            order = np.argsort(values[front, 0])
            axis.plot(
                values[front][order, 0],
                values[front][order, 1],
                "o-",
                color="tab:red",
                ms=5,
                lw=1,
                label="non-dominated",
            )
        axis.set_xlabel(labels[i])
        axis.set_ylabel(labels[j])
        # Objectives that span decades (cooperative against feedback-only
        # attitude errors) on a log scale.
        for name, set_scale in ((names[i], axis.set_xscale), (names[j], axis.set_yscale)):
            if _spans_decades(values_of[name]):
                set_scale("log")
        axis.grid(True, alpha=0.3)
    for axis in list(axes.flat)[len(pairs) :]:
        axis.set_visible(False)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    if handles:
        figure.legend(handles, labels, loc="upper right", fontsize=8)
    figure.suptitle(f"{spec.name}: {len(feasible)} feasible of {len(rows)} runs", fontsize=10)
    figure.tight_layout()
    temporary = path.with_name(path.stem + ".tmp" + path.suffix)
    figure.savefig(temporary, dpi=dpi)
    temporary.replace(path)
    return path


def _spans_decades(values: list) -> bool:
    positive = [value for value in values if value > 0.0]
    return len(positive) == len(values) and len(values) > 1 and max(values) > 100 * min(values)


def _axis_label(objective) -> str:
    from saros_drake.study.spec import OBJECTIVE_KINDS

    unit = OBJECTIVE_KINDS[objective.kind][1]
    return f"{objective.name} ({unit})" if unit else objective.name


def reproduce_command(spec: StudySpec, row: dict) -> str:
    """The command that runs this study's run ``row`` again: ``saros run``
    with its overrides when they say everything about it, else the study's
    own rerun (which applies the Context's dispersions too)."""
    from saros_drake.study.worker import run_overrides

    if any(dispersion.in_context for dispersion in spec.dispersions) or spec.source == "":
        study = shlex.quote(spec.source or "STUDY.yaml")
        return f"saros study {study} --rerun {row['run_id']}"
    design = {variable.path: _design_value(row[variable.path]) for variable in spec.design}
    # The base's own overrides, then the run's (its design values and its
    # draws of config fields), as the worker applied them.
    overrides = list(spec.overrides)
    overrides += run_overrides(spec, {"run_id": row["run_id"], "design": design})[0]
    parts = ["saros", "run", shlex.quote(spec.scenario)]
    if spec.duration is not None:
        parts += ["--duration", repr(spec.duration)]
    for override in overrides:
        parts += ["--set", shlex.quote(override)]
    return " ".join(parts)


def _design_value(cell):
    """A table cell of a design value back as the value (lists were written
    as YAML flow)."""
    if isinstance(cell, str):
        import yaml

        return yaml.safe_load(cell)
    return cell


def _format(value) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def write_study_md(
    spec: StudySpec,
    rows: list[dict],
    path: Path,
    *,
    engine: str,
    wall_time: float,
    session_runs: int,
    stopped: str = "",
) -> Path:
    """The study's summary: what ran where, how fast, how many failed; the
    objectives' statistics; every Pareto-optimal run with its design values,
    objectives and the command that reproduces it."""
    names = [objective.name for objective in spec.objectives]
    finished = [row for row in rows if row.get("status") == OK]
    failed = [row for row in rows if row.get("status") != OK]
    feasible = feasible_rows(spec, rows)
    front = pareto_rows(spec, rows)
    lines = [f"# Study {spec.name}", ""]
    if stopped:
        lines += [
            f"**{stopped}**: {len(rows)} of {spec.total_runs} runs done; run the same "
            "command again to continue.",
            "",
        ]
    per_hour = 3600.0 * session_runs / wall_time if wall_time > 0 and session_runs else math.nan
    lines += [
        f"- base scenario: `{spec.scenario}`"
        + (f", shortened to {spec.duration:g} s" if spec.duration else ""),
        f"- mode: {spec.mode}; seed {spec.seed}; {spec.total_runs} runs planned",
        f"- engine: {engine}; this session: {session_runs} runs in {wall_time:.1f} s "
        f"({per_hour:.0f} runs per hour with every overhead)",
        f"- runs: {len(rows)} in the table, {len(finished)} finished, {len(failed)} failed, "
        f"{len(feasible)} passed every criterion (the constraints)",
        "",
        "## Objectives (minimized), over the runs that passed",
        "",
        "| objective | what | min | mean | std | p95 | max |",
        "|---|---|---|---|---|---|---|",
    ]
    from saros_drake.study.spec import OBJECTIVE_KINDS

    for objective in spec.objectives:
        values = np.array([row[objective.name] for row in feasible], dtype=float)
        what = OBJECTIVE_KINDS[objective.kind][0]
        if objective.kind == "signal":
            what = f"{objective.metric} of {objective.signal}"
        if len(values):
            stats = [
                values.min(),
                values.mean(),
                values.std(),
                np.percentile(values, 95),
                values.max(),
            ]
            cells = " | ".join(f"{v:.6g}" for v in stats)
        else:
            cells = " | ".join(["-"] * 5)
        what = what.replace("|", "\\|")  # a cell's |τ| is not a column
        lines.append(f"| {objective.name} | {what} | {cells} |")
    lines += ["", f"## Pareto-optimal runs ({len(front)})", ""]
    if front:
        header = ["run", *[v.path for v in spec.design], *names]
        lines.append("| " + " | ".join(header) + " |")
        lines.append("|" + "---|" * len(header))
        for row in front:
            cells = [
                str(row["run_id"]),
                *[_format(row[v.path]) for v in spec.design],
                *[_format(row[name]) for name in names],
            ]
            lines.append("| " + " | ".join(cells) + " |")
        lines += ["", "Each reproduced:", ""]
        for row in front:
            lines.append(f"- run {row['run_id']}: `{reproduce_command(spec, row)}`")
    else:
        lines.append("No run passed every criterion with finite objectives.")
    if failed:
        lines += ["", f"## Failed runs ({len(failed)})", ""]
        for row in failed[:50]:
            lines.append(f"- run {row['run_id']}: {row.get('error', '')}")
        if len(failed) > 50:
            lines.append(f"- ... and {len(failed) - 50} more (results.csv has them all)")
    lines += ["", f"Files: results.csv, results.parquet, {PARETO_PNG}.", ""]
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text("\n".join(lines), encoding="utf-8")
    temporary.replace(path)
    return path
