#!/usr/bin/env python3
"""Paper Fig. 6: quality against the guaranteed frame rate, adaptive vs regular subsampling.

For each scene and view on an orbit, and each frame rate F, renders one frame with
`hardline render --deadline-ms 1000/F` (the frame is due that long after its request,
tracing what the budget allows) in --mode adaptive and --mode subsample (the largest
subsampled frame that fits), and compares each with the full render: SSIM, AAPD, FLIP.
Writes fig6_{ssim,aapd,flip}.png, fig6.json and a table on stdout into --out.

Timings are this machine's: run it on quiet cores, the deadline is real time.

    python3 bench/quality/run_fig6.py --out build/quality-fig6
"""
from __future__ import annotations

import argparse
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import metrics  # noqa: E402
from render import (REFERENCE, RenderResult, RenderSettings, Variant, View, orbit_views, render,  # noqa: E402
                    snapshot_binary)
from run_quality import DEFAULT_MESHES, REPO, resolve_scenes, slug_of  # noqa: E402

MODES = ("adaptive", "subsample")
CELL_KEYS = (*metrics.METRICS, "traced_fraction", "missed")


def deadline_variant(mode: str, fps: float) -> Variant:
    """One frame in `mode` due 1000/fps ms after its request (hardline --deadline-ms)."""
    return Variant(f"{mode}_{fps:g}fps", mode, ("--deadline-ms", f"{1000.0 / fps:.3f}"))


def new_table(rates: list[float]) -> dict:
    """mode -> str(fps) -> CELL_KEYS -> one value per view, filled by render_view."""
    return {m: {str(f): {k: [] for k in CELL_KEYS} for f in rates} for m in MODES}


def render_view(settings: RenderSettings, scene: str, view: View, rates: list[float], out_dir: str,
                table: dict) -> RenderResult:
    """Renders the full frame of one view and, for each rate and mode, the deadline frame; appends
    each deadline frame's scores against the full frame to table; returns the full render."""
    full = render(settings, scene, view, REFERENCE, None, out_dir)
    ref = metrics.load_rgb8(full.image)
    for fps in rates:
        for mode in MODES:
            r = render(settings, scene, view, deadline_variant(mode, fps), None, out_dir)
            cell = table[mode][str(fps)]
            for k, val in metrics.compare(ref, metrics.load_rgb8(r.image)).items():
                cell[k].append(val)
            cell["traced_fraction"].append(r.stats["traced_fraction"])
            cell["missed"].append(bool(r.stats["missed"]))
    return full


def mean_table(table: dict) -> dict:
    """new_table's lists averaged over the views (missed: the share of frames that missed)."""
    return {m: {f: {k: (sum(map(float, v)) / len(v) if v else 0.0) for k, v in cells.items()}
                for f, cells in per.items()} for m, per in table.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--hardline", default=os.path.join(REPO, "build", "bin", "hardline"))
    ap.add_argument("--meshes", default=DEFAULT_MESHES)
    ap.add_argument("--scenes", help="as for run_quality.py (default: bunny, Buddha, dragon_res2)")
    ap.add_argument("--views", type=int, default=4)
    ap.add_argument("--fps", default="10,15,20,30,45,60", help="guaranteed frame rates (default %(default)s)")
    ap.add_argument("--width", type=int, default=1024)
    ap.add_argument("--height", type=int, default=768)
    ap.add_argument("--shading", default="scivis", choices=["scivis", "fast", "primary"])
    ap.add_argument("--ao-samples", type=int, default=16)
    ap.add_argument("--out", default=os.path.join(REPO, "build", "quality-fig6"))
    args = ap.parse_args(argv)

    scenes, notes = resolve_scenes(args.scenes, args.meshes)
    for n in notes:
        print(n, file=sys.stderr)
    if not scenes:
        print("run_fig6: no scenes to run", file=sys.stderr)
        return 1
    rates = sorted({float(f) for f in args.fps.split(",") if f.strip()})
    os.makedirs(args.out, exist_ok=True)
    binary, sha = snapshot_binary(args.hardline, args.out)
    settings = RenderSettings(hardline=binary, hardline_sha256=sha, width=args.width, height=args.height,
                              shading=("--shading", args.shading, "--ao-samples", str(args.ao_samples)))
    table = new_table(rates)
    for scene in scenes:
        for vi, view in enumerate(orbit_views(args.views)):
            out_dir = os.path.join(args.out, "renders", slug_of(scene), f"view{vi}")
            render_view(settings, scene, view, rates, out_dir, table)
            print(f"{slug_of(scene)} view {vi} done", file=sys.stderr)

    mean = mean_table(table)
    with open(os.path.join(args.out, "fig6.json"), "w") as f:
        json.dump({"scenes": [slug_of(s) for s in scenes], "views": args.views, "fps": rates,
                   "width": args.width, "height": args.height, "mean": mean, "per_view": table}, f, indent=1)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    for metric in metrics.METRICS:
        fig, ax = plt.subplots(figsize=(6, 4))
        for mode, style in (("adaptive", "-o"), ("subsample", "--s")):
            ax.plot(rates, [mean[mode][str(f)][metric] for f in rates], style, label=mode)
        ax.set_xlabel("guaranteed frame rate (fps)")
        ax.set_ylabel(metric.upper())
        ax.set_title(f"{metric.upper()} against the full render, {args.width}x{args.height}")
        ax.grid(True, alpha=0.3)
        ax.legend()
        fig.tight_layout()
        fig.savefig(os.path.join(args.out, f"fig6_{metric}.png"), dpi=120)
        plt.close(fig)

    print(f"{'fps':>5} {'mode':>10} {'SSIM':>7} {'AAPD':>7} {'FLIP':>7} {'traced':>7} {'missed':>7}")
    for fps in rates:
        for mode in MODES:
            c = mean[mode][str(fps)]
            print(f"{fps:5g} {mode:>10} {c['ssim']:7.4f} {c['aapd']:7.3f} {c['flip']:7.4f} "
                  f"{c['traced_fraction']:7.3f} {c['missed']:7.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
