"""The report's charts as PNG images, drawn by matplotlib's Agg renderer (no browser)."""

from __future__ import annotations

import io
import itertools
import textwrap
import threading
from dataclasses import dataclass
from typing import Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from app.reports.content import SessionContent

LINE = "#1f4e79"
TRIAL = "#f4b183"
CONTROL = "#a6a6a6"
BAR = "#9dc3e6"
SETTLED = "#1f4e79"
CROSS = "#c00000"
ACCEPTABLE = "#70ad47"
DPI = 150
# Figures are never shared, but matplotlib's font and text caches are global: requests
# served on several threads draw one at a time.
_DRAWING = threading.Lock()


@dataclass(frozen=True)
class Chart:
    """A PNG image with the words that say what it shows."""

    png: bytes
    width_cm: float
    height_cm: float
    title: str
    caption: str


# The legend's entry for the red cross both charts draw at the patient's stated preference.
_STATED_HANDLE = Line2D(
    [], [], color=CROSS, marker="X", linestyle="none", markersize=8,
    label="patient's stated preference",
)  # fmt: skip


def _png(figure: Figure) -> bytes:
    FigureCanvasAgg(figure)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=DPI)
    return buffer.getvalue()


def _figure(width_cm: float, height_cm: float) -> Figure:
    # At the PNG's resolution from the start, so that a layout made while fitting holds.
    return Figure(figsize=(width_cm / 2.54, height_cm / 2.54), dpi=DPI, layout="constrained")


def wrap_label(label: str, width: int = 12) -> str:
    """A label over lines of about ``width`` characters, broken only at spaces and hyphens:
    a word is never cut ("Very chall / enging")."""
    return "\n".join(textwrap.wrap(label, width, break_long_words=False)) or label


# Tick label sizes tried in turn until every label fits beside its neighbours.
TICK_SIZES = (7.0, 6.0, 5.5)


def _fit_ticks(figure: Figure, panels: list[tuple[Any, list[str]]]) -> None:
    """Shrink the level labels until none overlaps its neighbour; tilt those that still do.

    ``panels`` pairs each axes with its levels' labels, unwrapped.
    """
    FigureCanvasAgg(figure)
    crowded = panels
    for size in TICK_SIZES:
        for ax, _ in crowded:
            ax.tick_params(axis="x", labelsize=size)
        # Where the labels fall needs the layout, not the pixels: nothing is rasterised.
        figure.draw_without_rendering()
        crowded = [(ax, labels) for ax, labels in crowded if _overlapping(ax)]
        if not crowded:
            # Laid out for these labels already: saving need not lay it out again.
            figure.set_layout_engine("none")
            return
    for ax, labels in crowded:
        # Slanted, on one line each, a label needs no more width than its height: it can be
        # read at the first size again.
        ax.set_xticks(
            ax.get_xticks(),
            labels,
            rotation=35,
            ha="right",
            rotation_mode="anchor",
            fontsize=TICK_SIZES[0],
        )


def _overlapping(ax: Any) -> bool:
    boxes = [label.get_window_extent() for label in ax.get_xticklabels()]
    return any(left.x1 > right.x0 - 2 for left, right in itertools.pairwise(boxes))


def _stated(content: SessionContent) -> dict[str, int]:
    return dict((content.survey or {}).get("preferred") or {})


def policy_evolution(content: SessionContent, width_cm: float = 17.0) -> Chart:
    """Each parameter's level over session time; trial windows and clinician control marked."""
    parameters = content.space.parameters
    height_cm = 2.0 + 3.2 * len(parameters)
    figure = _figure(width_cm, height_cm)
    axes = figure.subplots(len(parameters), 1, sharex=True, squeeze=False)[:, 0]
    end = max(content.active_seconds, 1.0) / 60.0
    stated = _stated(content)
    for ax, parameter in zip(axes, parameters, strict=True):
        xs = [s["start"] / 60.0 for s in content.segments]
        ys = [s["behaviour"][parameter.name] for s in content.segments]
        if xs and parameter.trace == "steps":
            xs.append(max(content.segments[-1]["end"] / 60.0, xs[-1]))
            ys.append(ys[-1])
            ax.step(xs, ys, where="post", color=LINE, linewidth=2.2, zorder=3)
        elif xs:
            # A continuous value moves by fractions of a step: a trace through each
            # behaviour's middle, as Mitsunaga 2008 Fig. 6-7 draw them.
            mids = [(s["start"] + s["end"]) / 120.0 for s in content.segments]
            ax.plot(mids, ys, color=LINE, linewidth=1.4, marker=".", markersize=3, zorder=3)
        for trial in content.trials:
            ax.axvspan(trial.start / 60, trial.end / 60, color=TRIAL, alpha=0.45, lw=0, zorder=1)
        for control in content.controls:
            ax.axvspan(
                control.start / 60,
                control.end / 60,
                facecolor="none",
                edgecolor=CONTROL,
                hatch="///",
                lw=0,
                zorder=2,
            )
        for pause in content.pauses:
            ax.axvline(pause / 60, color="black", linestyle=":", linewidth=1.2, zorder=2)
        band = ((content.survey or {}).get("acceptable") or {}).get(parameter.name)
        if band:
            # The patient's acceptable interval, as Mitsunaga 2008 Fig. 6-7 draw it.
            ax.axhspan(band[0], band[1], color=ACCEPTABLE, alpha=0.25, lw=0, zorder=0)
        if parameter.name in stated:
            ax.axhline(stated[parameter.name], color=CROSS, linestyle="--", linewidth=1, zorder=2)
            ax.plot(
                [end], [stated[parameter.name]], marker="X", markersize=10, color=CROSS, zorder=4
            )
            ax.set_xlim(0, end * 1.02)
        else:
            ax.set_xlim(0, end)
        axis = parameter.axis()
        ticks = axis["ticks"]
        ax.set_yticks([t["value"] for t in ticks], [wrap_label(t["label"], 16) for t in ticks])
        ax.set_ylim(*axis["range"])
        ax.set_title(parameter.title, loc="left", fontsize=10, fontweight="bold")
        ax.tick_params(labelsize=8)
        ax.grid(axis="y", color="#dddddd", linewidth=0.6, zorder=0)
    axes[-1].set_xlabel("session time, minutes (pauses left out)", fontsize=9)
    handles = [
        Line2D([], [], color=LINE, linewidth=2.2, label="robot's level"),
        Patch(facecolor=TRIAL, alpha=0.45, label="robot trying another behaviour"),
    ]
    if content.controls:
        handles.append(
            Patch(facecolor="none", edgecolor=CONTROL, hatch="///", label="clinician decided")
        )
    if content.pauses:
        handles.append(Line2D([], [], color="black", linestyle=":", label="paused"))
    if stated:
        handles.append(_STATED_HANDLE)
    figure.legend(handles=handles, loc="outside lower center", ncols=3, fontsize=8, frameon=False)
    return Chart(
        png=_png(figure),
        width_cm=width_cm,
        height_cm=height_cm,
        title="How the robot's behaviour changed",
        caption="Each parameter's level over session time. Shaded: stretches in which the "
        "robot tried another behaviour to see how the patient does with it; unshaded: it "
        "kept one. "
        + ("Hatched: a clinician decided. " if content.controls else "")
        + ("Dotted: a pause. " if content.pauses else "")
        + ("Red cross and dashed line: what the patient said they preferred. " if stated else "")
        + (
            "Green band: the values they said were acceptable."
            if (content.survey or {}).get("acceptable")
            else ""
        ),
    )


# Levels (plus a margin each) that one row of panels holds at a readable size.
ROW_LEVELS = 16


def panel_grid(parameters: list) -> tuple[int, int]:
    """Rows and columns of the time-at-level panels: one row while their levels fit in it."""
    if len(parameters) <= 1 or sum(len(p.bins()) + 1 for p in parameters) <= ROW_LEVELS:
        return 1, max(len(parameters), 1)
    return -(-len(parameters) // 2), 2


def time_per_level(content: SessionContent, width_cm: float = 17.0) -> Chart:
    """Minutes of session time at each level of each parameter; the stated preference crossed."""
    parameters = content.space.parameters
    rows, columns = panel_grid(parameters)
    height_cm = 7.0 if rows == 1 else 1.5 + 5.5 * rows
    figure = _figure(width_cm, height_cm)
    # In one row, each parameter's panel as wide as its levels need, so that labels do not
    # collide; parameters with many levels (Mitsunaga's six) get two panels a row.
    grid = figure.subplots(
        rows,
        columns,
        squeeze=False,
        width_ratios=[len(p.bins()) + 1 for p in parameters] if rows == 1 else None,
    )
    axes = list(grid.flatten())
    for spare in axes[len(parameters) :]:
        spare.remove()
    stated = _stated(content)
    settled = content.settled_levels() or {}
    panels = []
    top = max(
        (v / 60.0 for by in content.seconds_at_level.values() for v in by.values()), default=1.0
    )
    top = max(top, 0.5)
    for ax, parameter in zip(axes, parameters, strict=False):
        seconds = content.seconds_at_level.get(parameter.name, {})
        bins = parameter.bins()
        keys = [b.key for b in bins]
        places = list(range(1, len(bins) + 1))
        minutes = [seconds.get(key, 0.0) / 60.0 for key in keys]
        here = settled.get(parameter.name)
        settled_key = None if here is None else parameter.bin_key(here)
        colours = [SETTLED if key == settled_key else BAR for key in keys]
        ax.bar(places, minutes, color=colours, width=0.7, zorder=2)
        for place, value in zip(places, minutes, strict=True):
            ax.text(place, value + top * 0.02, f"{value:.1f}", ha="center", va="bottom", fontsize=7)
        if parameter.name in stated:
            k = keys.index(parameter.bin_key(stated[parameter.name]))
            ax.plot(
                [places[k]],
                [minutes[k] + top * 0.2],
                marker="X",
                markersize=11,
                color=CROSS,
                zorder=3,
            )
        ax.set_xticks(places, [wrap_label(b.label, 10) for b in bins], fontsize=TICK_SIZES[0])
        panels.append((ax, [b.label for b in bins]))
        ax.set_ylim(0, top * 1.35)
        ax.set_title(parameter.title, loc="left", fontsize=10, fontweight="bold")
        ax.tick_params(axis="y", labelsize=8)
        ax.grid(axis="y", color="#dddddd", linewidth=0.6, zorder=0)
    for row in grid:
        row[0].set_ylabel("minutes", fontsize=9)
    handles = [
        Patch(facecolor=BAR, label="minutes at the level"),
        Patch(facecolor=SETTLED, label="the level the robot settled on"),
    ]
    if stated:
        handles.append(_STATED_HANDLE)
    figure.legend(handles=handles, loc="outside lower center", ncols=3, fontsize=8, frameon=False)
    _fit_ticks(figure, panels)
    return Chart(
        png=_png(figure),
        width_cm=width_cm,
        height_cm=height_cm,
        title="Time at each level",
        caption="Minutes of session time the robot spent at each level (pauses left out). "
        "Dark bar: where it settled."
        + (" Red cross: the level the patient said they preferred." if stated else ""),
    )


def charts(content: SessionContent, width_cm: float = 17.0) -> list[Chart]:
    """The report's charts; none for a session that never ran."""
    if not content.ran or content.active_seconds <= 0:
        return []
    with _DRAWING:
        return [policy_evolution(content, width_cm), time_per_level(content, width_cm)]
