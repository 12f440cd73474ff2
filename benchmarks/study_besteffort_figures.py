"""The best-effort study's figures (benchmarks/study_besteffort.py): five panels against the
varied value (loss, or the deadline), one curve per ``max_age_steps``, mean ± sample sd over
the fault seeds as error bars.

- ``besteffort.png``: against the loss of every link (base);
- ``besteffort_separating.png``: the same, two targets separating;
- ``besteffort_deadline.png``: against the step deadline (latency 5 ms + jitter U[0, 10] ms).
"""

from __future__ import annotations

from pathlib import Path

PANELS = (("split", "steps with the kept tree split"),
          ("disconnected", "steps with the true r-disk graph disconnected"),
          ("covered", "targets covered (mean, last 30 steps)"),
          ("divergence", "mean distance to the reliable run [m]"))
FIGURES = {
    "besteffort": ("loss of every link",
                   "Best-effort delivery, base setup (mean ± sd over 5 fault seeds)"),
    "besteffort_separating": ("loss of every link",
                              "Best-effort delivery, two targets separating (importance; mean ± "
                              "sd over 5 fault seeds)"),
    "besteffort_deadline": ("deadline [ms] (latency 5 ms + jitter U[0, 10] ms, no loss)",
                            "Best-effort delivery: deadline against latency (mean ± sd over "
                            "5 fault seeds)"),
}


def _count_axis(ax) -> None:
    """A count of steps: integer ticks from 0, so that an all-zero panel reads as 0."""
    ax.set_ylim(bottom=-0.5, top=max(5.0, ax.get_ylim()[1]))
    ax.yaxis.get_major_locator().set_params(integer=True)


def one_figure(grid: dict, xlabel: str, title: str, path: Path) -> Path:
    """``grid``: {(value, age): {measure: (mean, sd)}}; one curve per age."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ages = sorted({a for _, a in grid})
    fig, axes = plt.subplots(1, len(PANELS), figsize=(14, 3.4), layout="constrained")
    for ax, (key, label) in zip(axes, PANELS, strict=True):
        for age in ages:
            xs = sorted(v for v, a in grid if a == age)
            ax.errorbar(xs, [grid[(v, age)][key][0] for v in xs],
                        yerr=[grid[(v, age)][key][1] for v in xs], capsize=3, marker="o",
                        label=f"max_age_steps={age}")
        ax.set_xlabel(xlabel, fontsize=8)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[-2].legend(fontsize=8)
    _count_axis(axes[0])
    _count_axis(axes[1])
    fig.suptitle(title)
    fig.savefig(path, dpi=150)
    plt.close(fig)
    return path


def figures(grids: dict[str, dict], out: Path) -> list[Path]:
    return [one_figure(grids[name], *FIGURES[name], out / f"{name}.png")
            for name in FIGURES if name in grids]
