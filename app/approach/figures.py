"""The approach experiments' figures (matplotlib, Agg), the equivalents of Fig. 7-13."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle, Rectangle

from app.approach.experiments import HEADINGS, SIGNAL
from app.approach.grid import ACTIONS

MOVES = ACTIONS[:4]


def _save(fig, path: Path) -> str:
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path.name


def _regions(ax, grid: dict[str, Any]) -> None:
    """Outline the uncomfortable square (red) and the target ring (blue) on a grid map."""
    r, c = grid["issuer"]
    for size, colour in (
        (grid["uncomfortable"], "red"),
        (grid["uncomfortable"] + grid["target"], "blue"),
    ):
        ax.add_patch(
            Rectangle(
                (c - size - 0.5, r - size - 0.5),
                2 * size + 1,
                2 * size + 1,
                fill=False,
                ec=colour,
                lw=2,
            )
        )
    ax.plot(c, r, "k*", ms=12)


def grid_figures(summary: dict[str, Any], out: Path) -> dict[str, str]:
    """Fig. 7a-c (max Q per step), 7d-f (final Q per move) and 7g-i (final Q of PING)."""
    scenario, grid = summary["scenario"], summary["grid"]
    files = {}
    m = summary["max_q"]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.fill_between(
        m["step"], m["min"], m["max"], color="tab:blue", alpha=0.25, label="min-max over agents"
    )
    ax.plot(m["step"], m["mean"], color="tab:blue", label="mean")
    ax.set(
        xlabel="time step", ylabel="max Q", title=f"Largest Q-value per step, scenario {scenario}"
    )
    ax.legend(loc="lower right")
    files["max_q"] = _save(fig, out / f"grid-{scenario}-max-q.png")

    values = [np.array(summary["final_q"][a]) for a in MOVES]
    limit = max(np.abs(v).max() for v in values) or 1.0
    fig, axes = plt.subplots(2, 2, figsize=(8, 6), constrained_layout=True)
    for ax, name, v in zip(axes.flat, MOVES, values, strict=True):
        image = ax.imshow(v, cmap="coolwarm", vmin=-limit, vmax=limit)
        _regions(ax, grid)
        ax.set_title(name)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(image, ax=axes, shrink=0.8, label="mean final Q")
    fig.suptitle(f"Final Q per move, scenario {scenario}")
    files["q_actions"] = _save(fig, out / f"grid-{scenario}-q-moves.png")

    ping = np.array(summary["final_q"]["PING"])
    limit = np.abs(ping).max() or 1.0
    fig, ax = plt.subplots(figsize=(6.5, 5))
    image = ax.imshow(ping, cmap="coolwarm", vmin=-limit, vmax=limit)
    for (r, c), value in np.ndenumerate(ping):
        ax.text(
            c,
            r,
            f"{value:.2f}",
            ha="center",
            va="center",
            fontsize=6.5,
            fontweight="bold" if value > 0 else None,
        )
    _regions(ax, grid)
    fig.colorbar(image, ax=ax, shrink=0.8, label="mean final Q(PING)")
    p = summary["ping"]
    ax.set_title(
        f"Final Q of PING, scenario {scenario}: above zero in {p['above_zero_in_target']}/"
        f"{p['target_cells']} target cells, {p['above_zero_outside_target']} outside",
        fontsize=9,
    )
    files["ping"] = _save(fig, out / f"grid-{scenario}-q-ping.png")
    return files


def _smooth(values: np.ndarray) -> np.ndarray:
    window = max(1, len(values) // 50)
    if window == 1:
        return values
    kernel = np.ones(window) / window
    padded = np.concatenate([np.full(window - 1, values[0]), values])
    return np.convolve(padded, kernel, mode="valid")


def _field(ax, summary: dict[str, Any]) -> None:
    a = summary["approach"]
    x, y = a["issuer"]
    if summary["env"] == "uncomfortable":
        rings = ((a["target_radius"], "blue"), (a["uncomfortable_radius"], "red"))
    else:
        rings = ((a["disagreement_radius"], "salmon"), (a["stop_radius"], "darkred"))
    for radius, colour in rings:
        ax.add_patch(Circle((x, y), radius, fill=False, ec=colour, lw=1.5))
    ax.plot(x, y, "k*", ms=8)
    ax.set_xlim(0, 150)
    ax.set_ylim(0, 150)
    ax.set_aspect("equal")


def train_figures(
    summary: dict[str, Any], arrays: dict[str, np.ndarray], out: Path
) -> dict[str, str]:
    """Fig. 8/11 (discounted return), 9/12 (best agent's paths), 10/13 (signal probability)."""
    env, paper = summary["env"], summary["paper_figures"]
    files = {}
    returns = summary["returns"]
    fig, (ax, shares) = plt.subplots(
        2, 1, figsize=(6.5, 5.5), sharex=True, height_ratios=(2, 1), constrained_layout=True
    )
    episodes = np.arange(1, len(returns["train"]["mean"]) + 1)
    for phase, colour in (("train", "red"), ("validation", "blue")):
        mean = np.array(returns[phase]["mean"])
        ax.plot(
            episodes,
            _smooth(mean),
            color=colour,
            label=f"{phase} (mean of {summary['settings']['agents']})",
        )
    ax.set(
        ylabel="discounted return", title=f"Average discounted reward, {env} ({paper['returns']})"
    )
    ax.legend()
    # With gamma = 0.9 the return hardly tells a late success from circling (both near -10):
    # the outcomes show what the agents learned.
    for key, label, colour in (
        ("validation_success_share", f"{SIGNAL[env]} sent (C3)", "tab:green"),
        ("validation_failure_share", "failed (C1, C2)", "tab:gray"),
    ):
        shares.plot(episodes, _smooth(np.array(summary[key])), color=colour, label=label)
    shares.set(xlabel="episode", ylabel="share of validations", ylim=(0, 1))
    shares.legend(fontsize=8)
    files["returns"] = _save(fig, out / f"train-{env}-returns.png")

    path, prob, outcome, length, starts = (
        arrays[k] for k in ("path", "prob", "outcome", "length", "starts")
    )
    success = outcome == 1
    headings = starts[:, 2]
    signal = SIGNAL[env]
    fig, axes = plt.subplots(2, 4, figsize=(13, 7), constrained_layout=True)
    for ax, h in zip(axes.flat, HEADINGS, strict=True):
        chosen = np.flatnonzero(success & np.isclose(headings, h))
        for k in chosen:
            (line,) = ax.plot(*path[: length[k] + 1, k].T, lw=0.8)
            # The end is where the signal was sent; a path stopped at its start is only this dot.
            ax.plot(*path[length[k], k], "o", ms=3, color=line.get_color())
        _field(ax, summary)
        ax.set_title(f"start heading {h / np.pi:+.2f} pi: {len(chosen)} succeed", fontsize=9)
    fig.suptitle(
        f"Best agent's successful paths ({signal} ends them), {env} ({paper['trajectories']})"
    )
    files["trajectories"] = _save(fig, out / f"train-{env}-trajectories.png")

    fig, ax = plt.subplots(figsize=(6.5, 6))
    points, colours = [], []
    for k in np.flatnonzero(success):
        points.append(path[: length[k] + 1, k])
        colours.append(prob[: length[k] + 1, k])
    if points:
        p, c = np.concatenate(points), np.concatenate(colours)
        image = ax.scatter(p[:, 0], p[:, 1], c=c, cmap="coolwarm", vmin=0, vmax=1, s=3)
        fig.colorbar(image, ax=ax, shrink=0.8, label=f"P({signal})")
    _field(ax, summary)
    r = summary["rollouts"]
    radius = "none" if r["signal_radius"] is None else f"{r['signal_radius']:.1f}"
    ax.set_title(
        f"P({signal}) along successful paths ({paper['signal']})\n"
        f"likely from distance {radius} (zone radius {r['zone_radius']:g})",
        fontsize=9,
    )
    files["signal"] = _save(fig, out / f"train-{env}-{signal.lower()}-probability.png")
    files["compliance"] = compliance_figure(summary, arrays, out)
    return files


def compliance_figure(summary: dict[str, Any], arrays: dict[str, np.ndarray], out: Path) -> str:
    """Distance to the issuer along every path of the best agent, with the keep-out radius."""
    a, r = summary["approach"], summary["rollouts"]
    patient = summary.get("patient")
    scale = patient["metres_per_unit"] if patient else 1.0
    unit = "m" if patient else "field units"
    path, length = arrays["path"], arrays["length"]
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    for k in range(path.shape[1]):
        d = np.hypot(
            path[: length[k] + 1, k, 0] - a["issuer"][0],
            path[: length[k] + 1, k, 1] - a["issuer"][1],
        )
        ax.plot(d * scale, lw=0.5, alpha=0.5, color="tab:blue")
    ax.axhline(r["keep_out_radius"] * scale, color="red", label="personal space (keep-out radius)")
    if summary["env"] == "uncomfortable":
        ax.axhline(a["target_radius"] * scale, color="blue", ls="--", label="target radius")
    ax.set_ylim(0, None)
    who = (
        f"patient {patient['patient_code']} at {patient['distance_m']:g} m"
        if patient
        else summary["env"]
    )
    ax.set(
        xlabel="step",
        ylabel=f"distance to the issuer ({unit})",
        title=f"Personal-space compliance, {who}: {r['compliance']:.1%} of steps outside",
    )
    ax.title.set_fontsize(9)
    ax.legend(loc="upper right", fontsize=8)
    return _save(fig, out / f"train-{env_name(summary)}-compliance.png")


def env_name(summary: dict[str, Any]) -> str:
    return summary["env"]
