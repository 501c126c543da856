"""The paper's figures from job logs: deviations, gg-diagram, e_lat heat map, kappa/T_u along the
track, solver status, and box plots of |e_lat|; beyond them the static grid's map, the Pareto plot of
tracking against violations, the learning curve and the online noise estimate. Each is one PNG, written atomically."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from asnmpc.atomic import write_atomic  # noqa: E402
from asnmpc.control.base import STATUSES  # noqa: E402
from asnmpc.track.track import Track  # noqa: E402
from asnmpc.vehicle.ggv import Ggv  # noqa: E402


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    write_atomic(path, lambda p: fig.savefig(p, format="png", dpi=110))
    plt.close(fig)
    return path


def deviations(logs: dict[str, pd.DataFrame], path: Path) -> Path:
    """Velocity and lateral deviation over time (paper Fig. 3)."""
    fig, ax = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for name, log in logs.items():
        ax[0].plot(log["t"], log["e_v"], lw=0.8, label=name)
        ax[1].plot(log["t"], log["e_lat"], lw=0.8, label=name)
    ax[0].set_ylabel("e_v [m/s]")
    ax[1].set_ylabel("e_lat [m]")
    ax[1].set_xlabel("t [s]")
    ax[0].legend()
    return _save(fig, path)


def gg_diagram(logs: dict[str, pd.DataFrame], ggv: Ggv, path: Path) -> Path:
    """Longitudinal against lateral acceleration with the limit (paper Fig. 3)."""
    fig, ax = plt.subplots(figsize=(6, 6))
    for name, log in logs.items():
        ax.scatter(log["v_lon"] * log["psi_dot"], log["a"], s=1, alpha=0.5, label=name)
    phi = np.linspace(0, np.pi, 100)
    p = ggv.p
    for ax_lim, style in ((p.ax_max_high_mps2, "k-"), (p.ax_max_low_mps2, "k:")):
        ax.plot(ggv.ay_max * np.cos(phi), ax_lim * np.sin(phi), style, lw=1)
    for ax_lim, style in ((p.ax_min_high_mps2, "k-"), (p.ax_min_low_mps2, "k:")):
        ax.plot(ggv.ay_max * np.cos(phi), -abs(ax_lim) * np.sin(phi), style, lw=1)
    ax.set_xlabel("a_lat [m/s^2]")
    ax.set_ylabel("a_lon [m/s^2]")
    ax.set_aspect("equal")
    ax.legend(markerscale=8)
    return _save(fig, path)


def heatmap(logs: dict[str, pd.DataFrame], track: Track, path: Path) -> Path:
    """|e_lat| along the track (paper Fig. 5)."""
    n = len(logs)
    fig, axes = plt.subplots(1, n, figsize=(6 * n, 5), squeeze=False)
    vmax = max(float(np.abs(log["e_lat"]).max()) for log in logs.values()) or 1.0
    left, right = track.borders()
    for ax, (name, log) in zip(axes[0], logs.items()):
        for b in (left, right):
            ax.plot(b[:, 0], b[:, 1], color="0.6", lw=0.5)
        sc = ax.scatter(log["x_pos"], log["y_pos"], c=np.abs(log["e_lat"]), s=2, cmap="inferno", vmin=0, vmax=vmax)
        ax.set_title(f"{name}: max |e_lat| {np.abs(log['e_lat']).max():.2f} m")
        ax.set_aspect("equal")
        fig.colorbar(sc, ax=ax, label="|e_lat| [m]")
    return _save(fig, path)


def parameters(logs: dict[str, pd.DataFrame], track: Track, Ts: float, path: Path) -> Path:
    """kappa and T_u chosen along the track (paper Fig. 1), for the logs that have them (at least one)."""
    adaptive = {k: v for k, v in logs.items() if "kappa" in v}
    n = len(adaptive)
    fig, axes = plt.subplots(2, n, figsize=(6 * n, 9), squeeze=False)
    for j, (name, log) in enumerate(adaptive.items()):
        for i, (col, label, scale) in enumerate((("kappa", "kappa", 1.0), ("n_u", "T_u [s]", Ts))):
            ax = axes[i][j]
            ax.plot(track.x, track.y, color="0.7", lw=0.5)
            sc = ax.scatter(log["x_pos"], log["y_pos"], c=log[col] * scale, s=2, cmap="viridis")
            fig.colorbar(sc, ax=ax, label=label)
            ax.set_title(f"{name}: {label}")
            ax.set_aspect("equal")
    return _save(fig, path)


def status(logs: dict[str, pd.DataFrame], path: Path) -> Path:
    """Solver status over time (paper Fig. 6)."""
    fig, ax = plt.subplots(figsize=(10, 1 + 0.6 * len(logs)))
    codes = {s: i for i, s in enumerate(STATUSES)}
    for row, (name, log) in enumerate(logs.items()):
        c = log["status"].map(codes).to_numpy()
        bad = c != 0
        ax.scatter(log["t"][~bad], np.full((~bad).sum(), row), s=2, color="tab:green", marker="|")
        ax.scatter(log["t"][bad], np.full(bad.sum(), row), s=12, color="k", marker="|")
    ax.set_yticks(range(len(logs)), list(logs))
    ax.set_xlabel("t [s] (black: any status other than ok)")
    return _save(fig, path)


def boxplots(logs_by_group: dict[str, dict[str, pd.DataFrame]], path: Path) -> Path:
    """Box plots of |e_lat| per controller, one panel per group (paper Figs. 4, 7, 8, 9)."""
    n = len(logs_by_group)
    fig, axes = plt.subplots(1, n, figsize=(4 * n + 1, 4), squeeze=False)
    for ax, (group, logs) in zip(axes[0], logs_by_group.items()):
        ax.boxplot([np.abs(l["e_lat"]) for l in logs.values()], showfliers=True, flierprops={"markersize": 1})
        ax.set_xticks(range(1, len(logs) + 1), list(logs), rotation=20)
        ax.set_title(group)
        ax.set_ylabel("|e_lat| [m]")
    return _save(fig, path)


def static_grid(table: pd.DataFrame, path: Path) -> Path:
    """Mean max |e_lat| over the (kappa, n_u) grid, each cell annotated with its infeasible calls per run;
    cells with early stops are hatched."""
    e = table.pivot(index="kappa", columns="n_u", values="max_abs_e_lat_m")
    inf = table.pivot(index="kappa", columns="n_u", values="infeasible_calls")
    stops = table.pivot(index="kappa", columns="n_u", values="early_stops")
    fig, ax = plt.subplots(figsize=(1.0 * e.shape[1] + 3, 0.45 * e.shape[0] + 2))
    im = ax.imshow(e.to_numpy(), origin="lower", aspect="auto", cmap="viridis")
    for (i, j), v in np.ndenumerate(inf.to_numpy()):
        ax.text(j, i, f"{v:.1f}", ha="center", va="center", fontsize=7, color="w")
        if stops.to_numpy()[i, j] > 0:
            ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="//", edgecolor="r", lw=0))
    ax.set_xticks(range(e.shape[1]), [str(c) for c in e.columns])
    ax.set_yticks(range(e.shape[0]), [f"{k:g}" for k in e.index])
    ax.set_xlabel("n_u [nodes]")
    ax.set_ylabel("kappa")
    ax.set_title("mean max |e_lat| (colour), infeasible calls per run (text), early stops (hatched)")
    fig.colorbar(im, ax=ax, label="max |e_lat| [m]")
    return _save(fig, path)


def pareto(table: pd.DataFrame, path: Path, title: str | None = None) -> Path:
    """Mean max |e_lat| against true-h violations per run (95 % intervals): the static grid in grey with
    its front, the compared controllers labelled (``analysis.pareto.pareto_table``)."""
    from asnmpc.analysis.pareto import X, Y, front

    fig, ax = plt.subplots(figsize=(8, 5.5))
    grid = table[table.kind == "static grid"]
    other = table[table.kind != "static grid"]
    ax.errorbar(grid[X], grid[Y], xerr=grid[f"{X}_ci95"].fillna(0), yerr=grid[f"{Y}_ci95"].fillna(0), fmt="o", color="0.6", ms=4,
                elinewidth=0.6, label="static grid (kappa, n_u)")
    f = front(grid)
    ax.step(f[X], f[Y], where="post", color="0.3", lw=1.2, label="static front")
    for _, r in f.iterrows():
        ax.annotate(r.controller.removeprefix("ssnmpc-"), (r[X], r[Y]), xytext=(3, 3), textcoords="offset points", fontsize=6, color="0.3")
    for _, r in other.iterrows():
        ax.errorbar([r[X]], [r[Y]], xerr=[0 if np.isnan(r[f"{X}_ci95"]) else r[f"{X}_ci95"]],
                    yerr=[0 if np.isnan(r[f"{Y}_ci95"]) else r[f"{Y}_ci95"]], fmt="s", ms=6, capsize=3, label=f"{r.controller} ({r.position})")
    ax.set_xlabel("true-h violations per run [steps]")
    ax.set_ylabel("mean max |e_lat| [m]")
    if title:
        ax.set_title(title)
    ax.legend(fontsize=8)
    return _save(fig, path)


def _log(path: Path, columns: list[str], **read) -> pd.DataFrame | None:
    """The training log ``path`` with ``columns``, or None where it is missing or damaged (the curve goes without it:
    the command that reads the log reports the damage)."""
    try:
        log = pd.read_csv(path, **read)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError):
        return None
    return log if all(c in log for c in columns) else None


def learning_curve(folder: Path, path: Path) -> Path:
    """Episode rewards (rolling mean) and the fixed-seed evaluation return over training steps; below them,
    where ``eval.csv`` has them, the evaluation's violated and infeasible intervals per episode and its score."""
    e = _log(folder / "eval.csv", ["num_timesteps", "eval_return"])
    counts = e is not None and "violated_intervals" in e
    fig, axes = plt.subplots(2 if counts else 1, 1, figsize=(8, 7 if counts else 4), sharex=True, squeeze=False)
    ax = axes[0, 0]
    m = _log(folder / "monitor.monitor.csv", ["l", "r"], skiprows=1)
    if m is not None:
        if len(m):
            steps = m["l"].cumsum()
            ax.plot(steps, m["r"], ".", ms=2, alpha=0.3, color="tab:blue", label="episode return")
            ax.plot(steps, m["r"].rolling(50, min_periods=1).mean(), color="tab:blue", label="rolling mean (50 episodes)")
    if e is not None:
        ax.plot(e["num_timesteps"], e["eval_return"], "o-", color="tab:red", label="evaluation return (fixed seeds)")
        if "mean_max_abs_e_lat_m" in e:
            ax2 = ax.twinx()
            ax2.plot(e["num_timesteps"], e["mean_max_abs_e_lat_m"], "s--", color="tab:green", label="evaluation mean max |e_lat|")
            ax2.set_ylabel("mean max |e_lat| [m]")
            ax2.legend(loc="lower right")
    ax.set_ylabel("return")
    ax.legend(loc="upper left")
    if counts:
        low = axes[1, 0]
        low.plot(e["num_timesteps"], e["violated_intervals"], "o-", color="tab:orange", label="violated intervals per episode")
        low.plot(e["num_timesteps"], e["infeasible_intervals"], "^-", color="tab:purple", label="infeasible intervals per episode")
        low.set_ylabel("intervals per episode")
        low.legend(loc="upper left")
        score = low.twinx()
        score.plot(e["num_timesteps"], e["score"], "s--", color="0.3", label="selection score (lower is better)")
        score.set_ylabel("score [m]")
        score.legend(loc="upper right")
    axes[-1, 0].set_xlabel("environment steps")
    return _save(fig, path)


def sigma_estimates(series: dict[str, pd.DataFrame], path: Path) -> Path:
    """The online noise estimate against the true sigma over one run per loop (``bench --estimator``), a column each."""
    states = [c[4:] for c in next(iter(series.values())).columns if c.startswith("est_")]
    fig, ax = plt.subplots(len(states), len(series), figsize=(6 * len(series), 2.4 * len(states)), sharex=True, squeeze=False)
    for col, (name, df) in enumerate(series.items()):
        for a, state in zip(ax[:, col], states):
            a.plot(df["t"], df[f"est_{state}"], lw=0.8, label="estimate")
            a.plot(df["t"], df[f"true_{state}"], lw=1.2, ls="--", color="k", label="true")
            a.set_ylabel(f"sigma {state}")
        ax[0, col].set_title(f"sim={name}")
        ax[-1, col].set_xlabel("t [s]")
    ax[0, 0].legend(fontsize=8)
    return _save(fig, path)


def hotspots(bins: pd.DataFrame, spans: list[tuple[float, float]], path: Path) -> Path:
    """Along the track (one scenario and track of ``analysis.hotspots.bin_profile``): true-h violation steps per run
    and the share of runs whose max |e_lat| lies in each bin, per controller, with the hotspot segments shaded."""
    fig, ax = plt.subplots(2, 1, figsize=(11, 5.5), sharex=True)
    for c, g in bins.groupby("controller"):
        ax[0].step(g["start_m"], g["violation_steps"] / g["runs"], where="post", lw=0.9, label=c)
        ax[1].step(g["start_m"], g["max_runs"] / g["runs"], where="post", lw=0.9, label=c)
    for a in ax:
        for start, end in spans:
            a.axvspan(start, end, color="0.85", zorder=0)
    ax[0].set_ylabel("violation steps per run")
    ax[1].set_ylabel("share of runs with their max |e_lat| here")
    ax[1].set_xlabel("s [m] (hotspots shaded)")
    ax[0].legend(fontsize=8)
    return _save(fig, path)
