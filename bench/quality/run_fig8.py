#!/usr/bin/env python3
"""Paper Fig. 8: quality against the guaranteed frame rate on CT volumes, adaptive vs regular subsampling.

For each volume and each view on an orbit, renders the full-quality frame (`hardline render`
without a deadline; its frame time is the stats' time_ms.frame), then for each frame rate F
one frame with `--deadline-ms 1000/F` in --mode adaptive and --mode subsample, and compares
each with the full render (SSIM, AAPD, FLIP). Every render uses the transfer function --tf.
Writes into --out:

  fig8.json                per scene: full_frame_ms, and per fps and mode the mean SSIM, AAPD,
                           FLIP, traced share and share of missed deadlines; the summary
  fig8_{ssim,flip}.png     the metric against the frame rate, one line per scene and mode
  renders/SCENE/TF/viewK/  every render, reused by a rerun with the same options and binary

and prints the table and the summary: at --target-fps, is SSIM >= --ssim-min against the
full render, and does adaptive beat subsampling (SSIM higher and FLIP lower) at every fps.
Timings are this machine's: run it on quiet cores, the deadline is real time.

    python3 bench/quality/run_fig8.py --out build/quality-fig8 [--tf ct-skin] [--fps 10,20,30]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from render import RenderSettings, orbit_views, snapshot_binary  # noqa: E402
from run_fig6 import MODES, mean_table, new_table, render_view  # noqa: E402
from run_quality import REPO, resolve_scenes, slug_of  # noqa: E402

DEFAULT_VOLUMES = os.path.normpath(os.path.join(REPO, "..", "shared", "data", "volumes"))
DEFAULT_SCENES = ("ct_head_pitch.vdb", "ct_engine.vdb", "ct_bonsai.vdb")
TF_PRESETS = ("ct-bone", "ct-skin", "ct-soft-tissue")  # hardline's; --tf also takes a JSON file
PLOT_METRICS = ("ssim", "flip")  # the two the summary judges by


def run_scene(settings: RenderSettings, scene: str, args, rates: list[float], log) -> dict:
    """All views of one volume: the full frame time and the deadline frames' mean scores."""
    slug = slug_of(scene)
    table = new_table(rates)
    views = orbit_views(args.views, args.distance)
    full_ms = []
    t0 = time.monotonic()
    for vi, view in enumerate(views):
        # The transfer function is part of the folder, so renders with another --tf are kept too.
        out_dir = os.path.join(args.out, "renders", slug, slug_of(args.tf), f"view{vi}")
        full = render_view(settings, scene, view, rates, out_dir, table)
        # time_ms.frame: request to encoded image, the same span a deadline bounds (load is apart).
        full_ms.append(float(full.stats["time_ms"]["frame"]))
        log(f"  {slug} view {vi + 1}/{len(views)} (orbit {view.orbit}) {time.monotonic() - t0:5.0f} s; "
            f"full frame {full_ms[-1]:.1f} ms")
    mean = mean_table(table)
    return {
        "scene": scene,
        "views": [v.orbit for v in views],
        "full_frame_ms": sum(full_ms) / len(full_ms),
        "full_frame_ms_per_view": full_ms,
        # fps -> mode, as the figure reads (fig6's table is mode -> fps, keyed str(float)).
        "fps": {f"{f:g}": {m: mean[m][str(f)] for m in MODES} for f in rates},
        "per_view": table,
    }


def beats(cell: dict) -> dict:
    """Adaptive against subsampling at one frame rate (mean over views)."""
    a, s = cell["adaptive"], cell["subsample"]
    return {"ssim_gain": a["ssim"] - s["ssim"],
            "flip_ratio": a["flip"] / s["flip"] if s["flip"] > 0 else (1.0 if a["flip"] == 0 else float("inf")),
            # Strict: a tie (both frames trace every pixel, say) is no win.
            "pass": bool(a["ssim"] > s["ssim"] and a["flip"] < s["flip"])}


def summarize(scenes: dict, rates: list[float], target_fps: float, ssim_min: float) -> dict:
    key = f"{target_fps:g}"
    per_scene = {}
    for slug, s in scenes.items():
        at = s["fps"].get(key)  # None: --target-fps is not among --fps
        per_fps = {f: beats(cell) for f, cell in s["fps"].items()}
        per_scene[slug] = {
            "ssim_at_target": {m: at[m]["ssim"] for m in MODES} if at else None,
            "ssim_pass": {m: bool(at[m]["ssim"] >= ssim_min) for m in MODES} if at else None,
            "adaptive_vs_subsample": per_fps,
            "adaptive_beats_subsample": all(b["pass"] for b in per_fps.values()),
        }
    measured = [p for p in per_scene.values() if p["ssim_pass"] is not None]
    return {
        "target_fps": target_fps,
        "ssim_min": ssim_min,
        "fps": rates,
        "scenes": per_scene,
        "all_ssim_pass": {m: all(p["ssim_pass"][m] for p in measured) for m in MODES} if measured else None,
        "all_adaptive_beats_subsample": all(p["adaptive_beats_subsample"] for p in per_scene.values()),
    }


def report(result: dict) -> str:
    cfg, summ = result["config"], result["summary"]
    lines = [f"hardline Fig. 8 (volumes): {cfg['width']}x{cfg['height']}, {cfg['views']} views, tf {cfg['tf']}, "
             f"wall {result['wall_s']:.0f} s", "",
             f"{'scene':<16} {'full ms':>8} {'fps':>5} {'mode':>10} {'SSIM':>7} {'AAPD':>7} {'FLIP':>7} "
             f"{'traced':>7} {'missed':>7}"]
    for slug, s in result["scenes"].items():
        first = True
        for f, cell in s["fps"].items():
            for mode in MODES:
                c = cell[mode]
                head = f"{slug:<16} {s['full_frame_ms']:8.1f}" if first else f"{'':<16} {'':>8}"
                first = False
                lines.append(f"{head} {f:>5} {mode:>10} {c['ssim']:7.4f} {c['aapd']:7.3f} {c['flip']:7.4f} "
                             f"{c['traced_fraction']:7.3f} {c['missed']:7.2f}")
    ok = lambda b: "PASS" if b else "FAIL"  # noqa: E731
    lines += ["", f"== at {summ['target_fps']:g} fps: SSIM >= {summ['ssim_min']:.2f} against the full render "
              "(mean over views)"]
    for slug, p in summ["scenes"].items():
        if p["ssim_pass"] is None:
            lines.append(f"   {slug:<16} not measured ({summ['target_fps']:g} is not among --fps)")
            continue
        lines.append(f"   {slug:<16} " + "   ".join(f"{m} {p['ssim_at_target'][m]:.4f} {ok(p['ssim_pass'][m])}"
                                                    for m in MODES))
    if summ["all_ssim_pass"] is not None:
        lines.append(f"   {'all scenes':<16} " + "   ".join(f"{m} {ok(summ['all_ssim_pass'][m])}" for m in MODES))
    lines += ["", "== adaptive beats subsample at every fps (SSIM higher and FLIP lower)"]
    for slug, p in summ["scenes"].items():
        detail = "; ".join(f"{f} fps: SSIM {b['ssim_gain']:+.4f}, FLIP x{b['flip_ratio']:.3f}"
                           for f, b in p["adaptive_vs_subsample"].items())
        lines.append(f"   {slug:<16} {ok(p['adaptive_beats_subsample'])}  ({detail})")
    lines.append(f"   {'all scenes':<16} {ok(summ['all_adaptive_beats_subsample'])}")
    return "\n".join(lines) + "\n"


def plot(result: dict, metric: str, path: str) -> None:
    from plots import STYLE, TITLES  # first: plots picks the Agg backend (no display needed)

    import matplotlib.pyplot as plt

    cfg = result["config"]
    fig, ax = plt.subplots(figsize=(7.5, 4.8), dpi=110)
    for i, (slug, s) in enumerate(result["scenes"].items()):
        colour = f"C{i}"  # one colour per scene, the mode's line style from Fig. 5
        xs = [float(f) for f in s["fps"]]
        for j, mode in enumerate(MODES):
            style = {**STYLE[mode], "color": colour}
            # The full frame's time tells at which rates the deadline bites (full ms > 1000 / fps).
            label = f"{slug} (full {s['full_frame_ms']:.0f} ms), {mode}" if j == 0 else f"{slug}, {mode}"
            ax.plot(xs, [cell[mode][metric] for cell in s["fps"].values()], label=label, **style)
    ax.set_xticks(cfg["fps"])  # ticks on the rates measured, not matplotlib's round numbers
    ax.set_xlabel("guaranteed frame rate (fps)")
    ax.set_ylabel(metric.upper())
    ax.set_title(f"{TITLES[metric]} against the full render\n{cfg['width']}x{cfg['height']}, tf {cfg['tf']}, "
                 f"mean over {cfg['views']} views", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--hardline", default=os.path.join(REPO, "build", "bin", "hardline"))
    ap.add_argument("--volumes", default=DEFAULT_VOLUMES, help="folder of the shared volumes (default %(default)s)")
    ap.add_argument("--scenes", help="comma list of volume names in --volumes (with or without .vdb), paths, "
                    "or 'all' (every .vdb in --volumes); default: " + ",".join(DEFAULT_SCENES))
    ap.add_argument("--tf", default="ct-bone",
                    help=f"transfer function: {', '.join(TF_PRESETS)} or FILE.json (default %(default)s)")
    ap.add_argument("--views", type=int, default=4)
    ap.add_argument("--distance", type=float, default=2.2, help="orbit distance in bounding radii (default %(default)s)")
    ap.add_argument("--fps", default="10,20,30", help="guaranteed frame rates (default %(default)s)")
    ap.add_argument("--width", type=int, default=1024)
    ap.add_argument("--height", type=int, default=768)
    ap.add_argument("--shading", default="scivis", choices=["scivis", "fast", "primary"])
    ap.add_argument("--ao-samples", type=int, default=16)
    ap.add_argument("--target-fps", type=float, default=30.0, help="frame rate of the SSIM check (default %(default)s)")
    ap.add_argument("--ssim-min", type=float, default=0.90, help="SSIM the check asks for (default %(default)s)")
    ap.add_argument("--out", default=os.path.join(REPO, "build", "quality-fig8"))
    args = ap.parse_args(argv)

    if not os.access(args.hardline, os.X_OK):
        print(f"run_fig8: {args.hardline} not found; build it: cmake --build build -j2 --target hardline",
              file=sys.stderr)
        return 2
    scenes, notes = resolve_scenes(args.scenes, args.volumes, DEFAULT_SCENES, (".vdb",))
    for n in notes:
        print("run_fig8:", n, file=sys.stderr)
    if not scenes:
        print("run_fig8: no scenes to run", file=sys.stderr)
        return 1
    rates = sorted({float(f) for f in args.fps.split(",") if f.strip()})
    os.makedirs(args.out, exist_ok=True)
    # A private copy of the binary: a rebuild of build/ during the run must not change it.
    binary, sha = snapshot_binary(args.hardline, args.out)
    shading = ("--shading", args.shading, "--ao-samples", str(args.ao_samples))
    settings = RenderSettings(hardline=binary, hardline_sha256=sha, width=args.width, height=args.height,
                              shading=shading, tf=args.tf)
    log = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    log(f"run_fig8: {len(scenes)} volume(s) x {args.views} views x {len(rates)} fps x {len(MODES)} modes "
        f"at {args.width}x{args.height}, tf {args.tf}, into {args.out}")
    t0 = time.monotonic()
    result = {
        "config": {"width": args.width, "height": args.height, "views": args.views, "distance": args.distance,
                   "fps": rates, "tf": args.tf, "shading": list(shading), "hardline": args.hardline,
                   "hardline_sha256": sha, "full_frame_ms": "stats time_ms.frame of the render without a deadline",
                   # A volume frame does not trace the background around the volume, so a finished
                   # adaptive frame can show a share well below 1.
                   "traced_fraction": "pixels traced / all pixels (hardline stats traced_fraction)",
                   "deadline_ms": {f"{f:g}": 1000.0 / f for f in rates}},
        "notes": notes,
        # Renders run one after another: the deadline is real time, a second render would steal its cores.
        "scenes": {slug_of(s): run_scene(settings, s, args, rates, log) for s in scenes},
    }
    result["wall_s"] = time.monotonic() - t0
    result["summary"] = summarize(result["scenes"], rates, args.target_fps, args.ssim_min)
    with open(os.path.join(args.out, "fig8.json"), "w") as f:
        json.dump(result, f, indent=1)
    for metric in PLOT_METRICS:
        plot(result, metric, os.path.join(args.out, f"fig8_{metric}.png"))
    print(report(result), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
