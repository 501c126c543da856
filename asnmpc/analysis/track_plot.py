"""PNG of a track: borders and the race line coloured by the reference speed."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from asnmpc.atomic import write_atomic  # noqa: E402
from asnmpc.track.track import Track  # noqa: E402


def plot_track(track: Track, path: Path) -> None:
    left, right = track.borders()
    fig, ax = plt.subplots(figsize=(8, 6), dpi=120)
    for b in (left, right):
        ax.plot([*b[:, 0], b[0, 0]], [*b[:, 1], b[0, 1]], color="0.3", lw=0.8)
    sc = ax.scatter(track.x, track.y, c=track.v_ref, s=2, cmap="viridis")
    ax.plot(track.x[0], track.y[0], "r>", ms=8, label="start")
    fig.colorbar(sc, ax=ax, label="reference speed [m/s]")
    f = track.figures()
    ax.set_title(f"{track.name}: {f['length_m']} m, lap {f['lap_time_s']} s, v_max {f['v_max_mps']} m/s")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="best")
    fig.tight_layout()
    write_atomic(path, lambda p: fig.savefig(p, format="png"))
    plt.close(fig)
