"""The figures of a study: Fig. 5 style bars for the paper's comparison,
and objects placed against the swept value for a sweep."""

from pathlib import Path

import numpy as np

from gazedrake.decision.strategies import strategy_entry, strategy_names
from gazedrake.experiment.specs import ORACLE_CONDITION
from gazedrake.experiment.statistics import condition_order, level_order
from gazedrake.output_files import save_whole


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _colours(conditions):
    """Condition -> colour: a strategy's registered colour, grey for the
    oracle, else the palette's by position."""
    palette = _pyplot().get_cmap("tab10").colors
    fixed = {name: strategy_entry(name).colour for name in strategy_names()}
    fixed[ORACLE_CONDITION] = (0.45,) * 3
    return {c: fixed.get(c) or palette[(i + 3) % 10]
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


def paper_figure(stats, tests, title: str):
    """Fig. 5 style: mean objects placed per condition, grouped by
    sensitivity, with 95% CI error bars; stars mark a Holm-corrected
    Welch p (``p_holm`` of ``statistics.family_tests``) < 0.05 of the
    study's first focal strategy (the first test's reference: reward in
    Fig. 5) against that condition. Returns the matplotlib figure."""
    plt = _pyplot()
    sensitivities = sorted({e["sensitivity"] for e in stats})
    conditions = condition_order({e["condition"] for e in stats})
    colours = _colours(conditions)
    by = {(e["sensitivity"], e["condition"]): e for e in stats}
    reference = tests[0]["reference"] if tests else "reward"
    p = {(t["sensitivity"], t["condition"]): t["p_holm"] for t in tests
         if t["reference"] == reference}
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
    ax.set_xticks(range(len(sensitivities)))
    ax.set_xticklabels([f"grasp sensitivity {s * 100:g} cm"
                        for s in sensitivities])
    ax.set_ylabel("objects correctly placed per trial\n(mean, 95% CI)")
    ax.set_ylim(0, top * 1.08 + 0.5)
    ax.set_title(f"{title}\n* / ** above a bar: {reference} differs from it\n"
                 "(two-tailed Welch t-test, Holm-corrected p < 0.05 / 0.01)",
                 fontsize=9)
    ax.grid(axis="y", alpha=0.3)
    ax.set_axisbelow(True)
    _legend_below(fig, ax)
    return fig


def plot_paper(stats, tests, path: Path, title: str):
    """Writes ``paper_figure(...)`` to ``path`` (PNG)."""
    fig = paper_figure(stats, tests, title)
    save_whole(path, lambda temporary: fig.savefig(temporary, dpi=150))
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
    save_whole(path, lambda temporary: fig.savefig(temporary, dpi=150))
    plt.close(fig)


MAP_FONT_SIZE = 11
"""Points: legible with the figure (9 in wide) shown 900 px wide."""


def map_figure(cells, title: str):
    """Reward minus each baseline over the map (``statistics.map_cells``):
    one row of panels per observation-noise level, one column per
    baseline; field of view across, grasp sensitivity up. A cell's colour
    and first line are the difference in objects placed, "*" marks a
    Holm-corrected Welch p < 0.05 and "†" a Holm-corrected paired t
    p < 0.05; the second line is the Welch 95% interval's half width, and
    n (trials per condition) is in the title when every cell has the same,
    else in each cell. Returns the figure."""
    from gazedrake.experiment.specs import parse_map_level
    plt = _pyplot()
    grid = {}
    for cell in cells:
        fov, noise = parse_map_level(cell["level"])
        grid[(noise, cell["baseline"], fov, cell["sensitivity"])] = cell
    noises = sorted({k[0] for k in grid})
    baselines = list(dict.fromkeys(c["baseline"] for c in cells))
    fovs = sorted({k[2] for k in grid})
    sensitivities = sorted({k[3] for k in grid})
    counts = {(c["n_reference"], c["n_baseline"]) for c in cells}
    same_n = len(counts) == 1
    limit = max([abs(c["difference"]) for c in cells] + [1e-9])
    fig, axes = plt.subplots(
        len(noises), len(baselines), squeeze=False, sharex=True,
        sharey=True, layout="constrained",
        figsize=(9.0, 1.6 + (0.75 + 0.62 * len(sensitivities))
                 * len(noises)))
    for row, noise in enumerate(noises):
        for col, baseline in enumerate(baselines):
            image = _map_panel(axes[row][col], grid, noise, baseline, fovs,
                               sensitivities, limit, same_n)
            axes[row][col].set_title(
                f"reward − {baseline}, noise x{noise:g}",
                fontsize=MAP_FONT_SIZE)
        axes[row][0].set_ylabel("sensitivity (cm)", fontsize=MAP_FONT_SIZE)
    for ax in axes[-1]:
        ax.set_xlabel("vertical field of view (deg)", fontsize=MAP_FONT_SIZE)
    bar = fig.colorbar(image, ax=axes.ravel().tolist(), shrink=0.6,
                       label="reward minus baseline (objects placed)")
    bar.ax.tick_params(labelsize=MAP_FONT_SIZE - 1)
    bar.set_label("reward minus baseline (objects placed)",
                  fontsize=MAP_FONT_SIZE)
    n_text = (f"n = {counts.pop()[0]} trials per condition, "
              if same_n else "")
    fig.suptitle(f"{title}\n{n_text}± Welch 95% CI half width; "
                 "Holm-corrected * Welch, † paired t p < 0.05",
                 fontsize=MAP_FONT_SIZE)
    return fig


def _map_panel(ax, grid, noise, baseline, fovs, sensitivities, limit,
               same_n):
    """One heatmap of ``map_figure``; returns its image."""
    values = np.full((len(sensitivities), len(fovs)), np.nan)
    mine = {(fov, s): cell for (n, b, fov, s), cell in grid.items()
            if n == noise and b == baseline}
    for (fov, s), cell in mine.items():
        values[sensitivities.index(s), fovs.index(fov)] = cell["difference"]
    image = ax.imshow(values, cmap="RdBu", vmin=-limit, vmax=limit,
                      origin="lower", aspect="auto")
    for (fov, s), cell in mine.items():
        marks = ("*" if cell["p_welch_holm"] < 0.05 else "") + (
            "†" if cell["p_paired_holm"] < 0.05 else "")
        half = (cell["ci_high"] - cell["ci_low"]) / 2
        text = f"{cell['difference']:+.1f}{marks}\n±{half:.1f}"
        if not same_n:
            text += f"\nn={cell['n_reference']}/{cell['n_baseline']}"
        ax.text(fovs.index(fov), sensitivities.index(s), text, ha="center",
                va="center", fontsize=MAP_FONT_SIZE - 1,
                color="white" if abs(cell["difference"]) > 0.6 * limit
                else "black")
    ax.set_xticks(range(len(fovs)), [f"{f:g}" for f in fovs],
                  fontsize=MAP_FONT_SIZE - 1)
    ax.set_yticks(range(len(sensitivities)),
                  [f"{s * 100:g}" for s in sensitivities],
                  fontsize=MAP_FONT_SIZE - 1)
    return image


def plot_map(cells, path: Path, title: str):
    """Writes ``map_figure(...)`` to ``path`` (PNG)."""
    fig = map_figure(cells, title)
    save_whole(path, lambda temporary: fig.savefig(temporary, dpi=150))
    _pyplot().close(fig)
