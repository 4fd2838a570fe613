"""The figures of a study: Fig. 5 style bars for the paper's comparison,
and objects placed against the swept value for a sweep."""

from pathlib import Path

import numpy as np

from gazedrake.experiment.specs import ORACLE_CONDITION
from gazedrake.experiment.statistics import condition_order, level_order


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _colours(conditions):
    palette = _pyplot().get_cmap("tab10").colors
    fixed = {"reward": palette[0], "random": palette[1],
             "round_robin": palette[2], "uncertainty": palette[4],
             "reward_uncertainty": palette[5],
             "full_information": palette[6], "reward_horizon": palette[9], ORACLE_CONDITION: (0.45,) * 3,
             "arm_targets": palette[8]}
    return {c: fixed.get(c, palette[(i + 3) % 10])
            for i, c in enumerate(conditions)}


def _legend_below(fig, ax, fontsize=8):
    """A figure legend under the axes, in as many columns as fit within
    the axes' width, inside the figure (constrained layout makes room)."""
    handles, labels = ax.get_legend_handles_labels()
    renderer = fig.canvas.get_renderer()
    for columns in range(len(labels), 0, -1):
        legend = fig.legend(handles, labels, loc="outside lower center",
                            ncol=columns, fontsize=fontsize, framealpha=0.9)
        fig.canvas.draw()
        if columns == 1 or legend.get_window_extent(renderer).width <= \
                ax.get_window_extent(renderer).width:
            return legend
        legend.remove()


def paper_figure(stats, tests, title: str, ceiling=None):
    """Fig. 5 style: mean objects placed per condition, grouped by
    sensitivity, with 95% CI error bars; stars mark Welch p < 0.05 of
    reward against that condition; a dashed line marks ``ceiling`` (the
    object pool, task.max_objects: no trial can place more). Returns the
    matplotlib figure."""
    plt = _pyplot()
    sensitivities = sorted({e["sensitivity"] for e in stats})
    conditions = condition_order({e["condition"] for e in stats})
    colours = _colours(conditions)
    by = {(e["sensitivity"], e["condition"]): e for e in stats}
    p = {(t["sensitivity"], t["condition"]): t["p"] for t in tests}
    width = 0.8 / len(conditions)
    fig, ax = plt.subplots(
        figsize=(max(6.0, 1.2 + 0.55 * len(conditions)
                     * len(sensitivities)), 5.0), layout="constrained")
    top = 0.0
    for j, condition in enumerate(conditions):
        bars = [(i + (j - (len(conditions) - 1) / 2) * width, s, by[
            (s, condition)]) for i, s in enumerate(sensitivities)
            if (s, condition) in by and by[(s, condition)]["n"]]
        if not bars:
            continue
        xs = [x for x, _, _ in bars]
        means = [e["mean"] for _, _, e in bars]
        halves = [e["ci_half_width"] if np.isfinite(e["ci_half_width"])
                  else 0.0 for _, _, e in bars]
        ax.bar(xs, means, width * 0.92, yerr=halves, capsize=3,
               color=colours[condition],
               label="oracle (ground-truth perception)"
               if condition == ORACLE_CONDITION else condition,
               edgecolor="black", linewidth=0.5,
               hatch="//" if condition == ORACLE_CONDITION else None)
        for x, m, h, (_, s, _) in zip(xs, means, halves, bars):
            top = max(top, m + h)
            pv = p.get((s, condition))
            if pv is not None and np.isfinite(pv) and pv < 0.05:
                ax.text(x, m + h + 0.15, "**" if pv < 0.01 else "*",
                        ha="center", va="bottom", fontsize=9)
    if ceiling is not None:
        ax.axhline(ceiling, color="0.3", linestyle="--", linewidth=1.0,
                   label=f"object pool (task.max_objects = {ceiling})")
        top = max(top, ceiling)
    ax.set_xticks(range(len(sensitivities)))
    ax.set_xticklabels([f"grasp sensitivity {s * 100:g} cm"
                        for s in sensitivities])
    ax.set_ylabel("objects correctly placed per trial\n(mean, 95% CI)")
    ax.set_ylim(0, top * 1.08 + 0.5)
    ax.set_title(f"{title}\n* / ** above a bar: reward differs from it "
                 "(two-tailed Welch t-test, p < 0.05 / 0.01)", fontsize=9)
    ax.grid(axis="y", alpha=0.3)
    ax.set_axisbelow(True)
    _legend_below(fig, ax)
    return fig


def plot_paper(stats, tests, path: Path, title: str, ceiling=None):
    """Writes ``paper_figure(...)`` to ``path`` (PNG)."""
    fig = paper_figure(stats, tests, title, ceiling)
    fig.savefig(path, dpi=150)
    _pyplot().close(fig)


def plot_sweep(stats, path: Path, xlabel: str, title: str):
    """Objects placed against the swept level, one line per condition and
    one panel per sensitivity (95% CI error bars)."""
    plt = _pyplot()
    sensitivities = sorted({e["sensitivity"] for e in stats})
    levels = sorted({e["level"] for e in stats}, key=level_order)
    try:
        positions = {level: float(level) for level in levels}
        ticks = None
    except ValueError:
        positions = {level: float(i) for i, level in enumerate(levels)}
        ticks = levels
    conditions = condition_order({e["condition"] for e in stats})
    colours = _colours(conditions)
    fig, axes = plt.subplots(1, len(sensitivities), squeeze=False,
                             sharey=True,
                             figsize=(5.0 * len(sensitivities), 4.0))
    for ax, s in zip(axes[0], sensitivities):
        for condition in conditions:
            points = sorted(((positions[e["level"]], e["mean"],
                              e["ci_half_width"]) for e in stats
                             if e["sensitivity"] == s
                             and e["condition"] == condition and e["n"]))
            if not points:
                continue
            x, y, h = zip(*points)
            ax.errorbar(x, y, yerr=[v if v == v else 0.0 for v in h],
                        marker="o", capsize=3, label=condition,
                        color=colours[condition])
        if ticks is not None:
            ax.set_xticks(range(len(ticks)))
            ax.set_xticklabels(ticks)
        ax.set_xlabel(xlabel)
        ax.set_title(f"grasp sensitivity {s * 100:g} cm", fontsize=10)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("objects correctly placed per trial\n"
                          "(mean, 95% CI)")
    axes[0][0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


def map_figure(cells, title: str):
    """Reward minus the best baseline over the map: one panel per
    observation-noise level, field of view across, grasp sensitivity up;
    each cell's colour and text are the difference in objects placed, "*"
    marks a two-tailed Welch p < 0.05 and "†" a paired t p < 0.05 (the
    baseline's name is below the number). Returns the figure."""
    from gazedrake.experiment.specs import parse_map_level
    plt = _pyplot()
    grid = {}
    for cell in cells:
        fov, noise = parse_map_level(cell["level"])
        grid[(noise, fov, cell["sensitivity"])] = cell
    noises = sorted({k[0] for k in grid})
    fovs = sorted({k[1] for k in grid})
    sensitivities = sorted({k[2] for k in grid})
    limit = max([abs(c["difference"]) for c in cells] + [1e-9])
    fig, axes = plt.subplots(
        1, len(noises), squeeze=False, sharey=True, layout="constrained",
        figsize=(max(7.0, 1.2 + 1.3 * len(fovs) * len(noises)),
                 1.8 + 0.8 * len(sensitivities)))
    for ax, noise in zip(axes[0], noises):
        values = np.full((len(sensitivities), len(fovs)), np.nan)
        for (n, fov, s), cell in grid.items():
            if n == noise:
                values[sensitivities.index(s), fovs.index(fov)] = \
                    cell["difference"]
        image = ax.imshow(values, cmap="RdBu", vmin=-limit, vmax=limit,
                          origin="lower", aspect="auto")
        for (n, fov, s), cell in grid.items():
            if n != noise:
                continue
            marks = ("*" if cell["p_welch"] < 0.05 else "") + (
                "†" if cell["p_paired"] < 0.05 else "")
            ax.text(fovs.index(fov), sensitivities.index(s),
                    f"{cell['difference']:+.1f}{marks}\n"
                    f"{cell['best_baseline']}", ha="center",
                    va="center", fontsize=7,
                    color="white" if abs(cell["difference"]) > 0.6 * limit
                    else "black")
        ax.set_xticks(range(len(fovs)), [f"{f:g}" for f in fovs])
        ax.set_yticks(range(len(sensitivities)),
                      [f"{s * 100:g}" for s in sensitivities])
        ax.set_xlabel("vertical field of view (degrees)")
        ax.set_title(f"observation noise x{noise:g}", fontsize=9)
    axes[0][0].set_ylabel("grasp sensitivity (cm)")
    fig.colorbar(image, ax=axes[0].tolist(), shrink=0.9,
                 label="reward minus best baseline\n(objects placed)")
    fig.suptitle(f"{title}\n* Welch p < 0.05, † paired t p < 0.05 "
                 "(two-tailed)\nname: the better baseline", fontsize=8,
                 wrap=True)
    return fig


def plot_map(cells, path: Path, title: str):
    """Writes ``map_figure(...)`` to ``path`` (PNG)."""
    fig = map_figure(cells, title)
    fig.savefig(path, dpi=150)
    _pyplot().close(fig)
