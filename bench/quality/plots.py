"""Paper Fig. 5 plots: a quality metric against the number of primary rays (log axis),
one line per variant, from the table that run_quality.py writes (quality.json)."""
from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from metrics import HIGHER_IS_BETTER, METRICS  # noqa: E402

TITLES = {"ssim": "SSIM (higher is better)", "aapd": "AAPD, 0-255 (lower is better)",
          "flip": "mean FLIP error (lower is better)",
          "ssim_object": "object-only SSIM (higher is better)",
          "flip_object": "object-only mean FLIP error (lower is better)"}
STYLE = {
    "subsample": dict(color="black", linestyle="--", marker="s", linewidth=2.2),
    "pattern": dict(color="grey", linestyle=":", marker="D", linewidth=2.0),
    "adaptive": dict(color="tab:red", linestyle="-", marker="o", linewidth=2.6),
    "reuse": dict(color="tab:green", linestyle="-.", marker="^", linewidth=2.6),
    **{t: dict(color=c, marker=".", linewidth=1.3) for t, c in [
        ("contours", "tab:blue"), ("silhouettes", "tab:orange"), ("suggestive", "tab:green"),
        ("highlights", "tab:purple"), ("ridges", "tab:brown"), ("valleys", "tab:olive")]},
}


def _series(table: dict, variant: str, metric: str) -> tuple[list[float], list[float]]:
    rows = sorted(table[variant].values(), key=lambda r: r["rays_mean"])
    return [r["rays_mean"] for r in rows], [r[metric]["mean"] for r in rows]


def plot_metric(table: dict, labels: dict[str, str], metric: str, title: str, path: str,
                pixels: int | None = None) -> None:
    """table: variant -> fraction -> {"rays_mean", metric: {"mean"}}."""
    fig, ax = plt.subplots(figsize=(9.5, 5.4), dpi=110)
    for variant in table:
        xs, ys = _series(table, variant, metric)
        style = STYLE.get(variant, dict(marker=".", linewidth=1.3))
        ax.plot(xs, ys, label=labels.get(variant, variant), **style)
    ax.set_xscale("log")
    ax.set_xlabel("primary rays traced (log scale)")
    ax.set_ylabel(metric.upper())
    if pixels:
        sec = ax.secondary_xaxis("top", functions=(lambda x: x / pixels, lambda f: f * pixels))
        sec.set_xlabel("share of the frame's pixels traced")
    fig.suptitle(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    handles, names = ax.get_legend_handles_labels()
    # Legend outside the axes, ordered best to worst at the right-most common point.
    last = {v: _series(table, v, metric)[1][-1] for v in table}
    order = sorted(range(len(names)), key=lambda i: last[list(table)[i]], reverse=HIGHER_IS_BETTER[metric])
    ax.legend([handles[i] for i in order], [names[i] for i in order], fontsize=8, loc="upper left",
              bbox_to_anchor=(1.02, 1.0), title="best to worst at the largest budget", title_fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_all(result: dict, labels: dict[str, str], out_dir: str) -> list[str]:
    pixels = result["config"]["width"] * result["config"]["height"]
    written = []
    for metric in METRICS:
        path = os.path.join(out_dir, f"fig5_{metric}.png")
        n = len(result["scenes"])
        plot_metric(result["mean"], labels, metric,
                    f"{TITLES[metric]}\nmean over {n} scene(s) x {result['config']['views']} views", path, pixels)
        written.append(path)
        for slug, scene in result["scenes"].items():
            path = os.path.join(out_dir, f"fig5_{metric}_{slug}.png")
            plot_metric(scene["variants"], labels, metric,
                        f"{TITLES[metric]}\n{slug}, mean over {len(scene['views'])} views", path, pixels)
            written.append(path)
    return written
