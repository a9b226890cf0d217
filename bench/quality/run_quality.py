#!/usr/bin/env python3
"""Paper Fig. 5: image quality against the number of rays traced, per feature type.

For each scene and each view of an orbit, renders the full frame (the reference), then
for each ray fraction: regular subsampling, the fractal pattern alone, the adaptive
method with all feature types, and the adaptive method with each type alone. Compares
every 8-bit sRGB result with the reference (SSIM, AAPD, FLIP), averages over the views
(and over the scenes for the main plots) and writes into --out:

  quality.json        per scene, variant and fraction: mean rays and per-view metrics
  fig5_{ssim,aapd,flip}.png            mean over the scenes, like paper Fig. 5
  fig5_{ssim,aapd,flip}_SCENE.png      per scene
  summary.txt         the table at --target-fraction and the target checks
  renders/            every render (PNG + hardline stats), reused by a later run with
                      the same options (--fresh renders again)

    python3 bench/quality/run_quality.py --out build/quality
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import metrics  # noqa: E402
from render import REFERENCE, VARIANTS, RenderSettings, orbit_views, render, snapshot_binary  # noqa: E402

REPO = os.path.dirname(os.path.dirname(HERE))
DEFAULT_MESHES = os.path.normpath(os.path.join(REPO, "..", "shared", "data", "meshes"))
# The full 871k-face dragon is left out of the default: the CLI recomputes its feature mesh
# (871k -> 50k faces, curvature, ridges) on every adaptive render, ~30 s each, which makes a
# default run take hours; stanford_dragon_res2 (203k faces) stands in. --scenes all adds it.
DEFAULT_SCENES = ("stanford_bunny.ply", "happy_buddha_113k.obj", "stanford_dragon_res2.ply")
MESH_EXTS = (".ply", ".obj", ".off", ".stl", ".gltf", ".glb")


def slug_of(scene: str) -> str:
    if scene.startswith("builtin:"):
        return "builtin_" + scene.split(":", 1)[1]
    return os.path.splitext(os.path.basename(scene))[0]


def resolve_scenes(spec: str | None, meshes_dir: str, defaults: tuple[str, ...] = DEFAULT_SCENES,
                   exts: tuple[str, ...] = MESH_EXTS) -> tuple[list[str], list[str]]:
    """Scene paths to run and messages about those skipped. defaults and exts default to the
    meshes; run_fig8.py passes the volumes folder with its .vdb defaults."""
    have = sorted(f for f in os.listdir(meshes_dir) if f.lower().endswith(exts)) \
        if os.path.isdir(meshes_dir) else []
    notes = []
    if not have and (spec is None or spec == "all"):
        hint = " (use --scenes builtin:default)" if exts == MESH_EXTS else ""
        notes.append(f"skipped the shared scenes: {meshes_dir} is absent or has no {'/'.join(exts)} files{hint}")
        return [], notes
    if spec is None:
        names = [n for n in defaults if n in have]
        for n in defaults:
            if n not in have:
                notes.append(f"skipped {n}: not in {meshes_dir}")
        return [os.path.join(meshes_dir, n) for n in names], notes
    if spec == "all":
        return [os.path.join(meshes_dir, n) for n in have], notes
    out = []
    for item in (s.strip() for s in spec.split(",")):
        if not item:
            continue
        if item.startswith("builtin:") or os.path.exists(item):
            out.append(item)
            continue
        match = [n for n in have if n == item or os.path.splitext(n)[0] == item]
        if match:
            out.append(os.path.join(meshes_dir, match[0]))
        else:
            notes.append(f"skipped {item}: neither a file nor a scene in {meshes_dir}")
    return out, notes


def summarize(values: list[float]) -> dict:
    return {"mean": float(np.mean(values)), "per_view": [float(v) for v in values]}


def run_scene(scene: str, args, settings: RenderSettings, variants: list[str], fractions: list[float],
              pool: ThreadPoolExecutor, log) -> dict:
    slug = slug_of(scene)
    views = orbit_views(args.views, args.distance)
    t0 = time.monotonic()
    per = {v: {f: [] for f in fractions} for v in variants}  # -> list of (rays, fraction, metrics, wall)
    ref_walls = []
    for k, view in enumerate(views):
        vdir = os.path.join(args.out, "renders", slug, f"view{k}")
        ref = render(settings, scene, view, REFERENCE, None, vdir, reuse=not args.fresh)
        ref_walls.append(ref.wall_s)
        ref_img = metrics.load_rgb8(ref.image)

        def job(v, f):
            r = render(settings, scene, view, VARIANTS[v], f, vdir, reuse=not args.fresh)
            return v, f, r, metrics.compare(ref_img, metrics.load_rgb8(r.image))

        futures = [pool.submit(job, v, f) for v in variants for f in fractions]
        for fut in futures:
            v, f, r, m = fut.result()
            per[v][f].append((r.rays, r.stats["traced_fraction"], m, r.wall_s))
        at = args.target_fraction if args.target_fraction in fractions else fractions[len(fractions) // 2]
        line = " ".join(f"{v}={per[v][at][-1][2]['ssim']:.4f}" for v in variants)
        log(f"  {slug} view {k + 1}/{len(views)} (orbit {view.orbit}) {time.monotonic() - t0:6.0f} s; "
            f"SSIM at {at:g}: {line}")
    table = {}
    for v in variants:
        table[v] = {}
        for f in fractions:
            rows = per[v][f]
            table[v][f"{f:g}"] = {
                "fraction": f,
                "rays_mean": float(np.mean([r[0] for r in rows])),
                "traced_fraction_mean": float(np.mean([r[1] for r in rows])),
                "render_wall_s_mean": float(np.mean([r[3] for r in rows])),
                **{m: summarize([r[2][m] for r in rows]) for m in metrics.METRICS},
            }
    return {
        "scene": scene,
        "views": [{"azimuth": v.azimuth, "elevation": v.elevation, "distance": v.distance} for v in views],
        "reference_wall_s_mean": float(np.mean(ref_walls)),
        "wall_s": time.monotonic() - t0,
        "variants": table,
    }


def mean_over_scenes(scenes: dict, variants: list[str], fractions: list[float]) -> dict:
    out = {}
    for v in variants:
        out[v] = {}
        for f in fractions:
            rows = [s["variants"][v][f"{f:g}"] for s in scenes.values()]
            out[v][f"{f:g}"] = {
                "fraction": f,
                "rays_mean": float(np.mean([r["rays_mean"] for r in rows])),
                "traced_fraction_mean": float(np.mean([r["traced_fraction_mean"] for r in rows])),
                **{m: {"mean": float(np.mean([r[m]["mean"] for r in rows])),
                       "per_scene": [r[m]["mean"] for r in rows]} for m in metrics.METRICS},
            }
    return out


def target_checks(table: dict, key: str, ssim_margin: float, flip_ratio: float) -> dict | None:
    if "adaptive" not in table or "subsample" not in table or key not in table["adaptive"]:
        return None
    a, s = table["adaptive"][key], table["subsample"][key]
    d_ssim = a["ssim"]["mean"] - s["ssim"]["mean"]
    ratio = a["flip"]["mean"] / s["flip"]["mean"] if s["flip"]["mean"] > 0 else float("inf")
    return {
        "fraction": key,
        "adaptive": {m: a[m]["mean"] for m in metrics.METRICS} | {"traced_fraction": a["traced_fraction_mean"]},
        "subsample": {m: s[m]["mean"] for m in metrics.METRICS} | {"traced_fraction": s["traced_fraction_mean"]},
        "ssim_gain": d_ssim,
        "ssim_pass": bool(d_ssim >= ssim_margin),
        "flip_ratio": ratio,
        "flip_pass": bool(ratio <= flip_ratio),
    }


def ranking(table: dict, key: str, metric: str) -> list[str]:
    better = metrics.HIGHER_IS_BETTER[metric]
    return sorted(table, key=lambda v: table[v][key][metric]["mean"], reverse=better)


def report(result: dict, key: str, args) -> str:
    lines = []
    cfg = result["config"]
    lines.append(f"hardline quality evaluation (paper Fig. 5): {cfg['width']}x{cfg['height']}, "
                 f"{cfg['views']} views, shading {' '.join(cfg['shading'])}, wall {result['wall_s']:.0f} s")
    tables = [(slug, s["variants"]) for slug, s in result["scenes"].items()]
    if len(tables) > 1:
        tables.append(("mean over scenes", result["mean"]))
    for name, table in tables:
        lines.append("")
        lines.append(f"== {name}: at {key} of the pixels (mean over views)")
        lines.append(f"   {'variant':<12} {'traced':>7} {'SSIM':>7} {'AAPD':>7} {'FLIP':>7}")
        for v in ranking(table, key, "ssim"):
            r = table[v][key]
            lines.append(f"   {v:<12} {r['traced_fraction_mean']:7.4f} {r['ssim']['mean']:7.4f} "
                         f"{r['aapd']['mean']:7.3f} {r['flip']['mean']:7.4f}")
        for m in metrics.METRICS:
            order = ranking(table, key, m)
            lines.append(f"   best to worst by {m.upper()}: {' > '.join(order)}")
    lines.append("")
    lines.append(f"== targets at {key}: adaptive SSIM >= subsample + {args.ssim_margin:g}; "
                 f"adaptive FLIP <= {args.flip_ratio:g} x subsample")
    for slug, chk in result["targets"].items():
        if chk is None:
            lines.append(f"   {slug:<24} (needs the adaptive and subsample variants at {key})")
            continue
        lines.append(
            f"   {slug:<24} SSIM {chk['adaptive']['ssim']:.4f} vs {chk['subsample']['ssim']:.4f} "
            f"(+{chk['ssim_gain']:.4f}) {'PASS' if chk['ssim_pass'] else 'FAIL'};  "
            f"FLIP {chk['adaptive']['flip']:.4f} vs {chk['subsample']['flip']:.4f} "
            f"(x{chk['flip_ratio']:.3f}) {'PASS' if chk['flip_pass'] else 'FAIL'}")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--hardline", default=os.path.join(REPO, "build", "bin", "hardline"), help="the hardline binary")
    ap.add_argument("--meshes", default=DEFAULT_MESHES, help="folder of the shared meshes (default %(default)s)")
    ap.add_argument("--scenes", help="comma list of mesh names in --meshes (with or without extension), paths, "
                    "builtin:default, or 'all' (every mesh in --meshes); default: " + ",".join(DEFAULT_SCENES))
    ap.add_argument("--views", type=int, default=8, help="views on the orbit (default %(default)s)")
    ap.add_argument("--distance", type=float, default=2.2, help="orbit distance in bounding radii (default %(default)s)")
    ap.add_argument("--fractions", default="0.02,0.05,0.1,0.2,0.4",
                    help="ray budgets as shares of the pixels (default %(default)s)")
    ap.add_argument("--variants", default=",".join(VARIANTS),
                    help="comma list from " + ",".join(VARIANTS) + " (default: all)")
    ap.add_argument("--width", type=int, default=512)
    ap.add_argument("--height", type=int, default=384)
    ap.add_argument("--shading", default="scivis", choices=["scivis", "fast", "primary"])
    ap.add_argument("--ao-samples", type=int, default=16,
                    help="AO rays per pixel (default %(default)s, hardline's own; AO is deterministic per pixel, "
                    "so traced pixels are identical in every variant)")
    ap.add_argument("--threads", type=int, default=0, help="hardline --threads (default: all cores)")
    ap.add_argument("--jobs", type=int, default=1,
                    help="renders at a time (default %(default)s; the feature-mesh preparation of an adaptive "
                    "render is single-threaded, so 2 nearly halves the wall time on 2 cores)")
    ap.add_argument("--target-fraction", type=float, default=0.1)
    ap.add_argument("--ssim-margin", type=float, default=0.02)
    ap.add_argument("--flip-ratio", type=float, default=0.8)
    ap.add_argument("--out", default=os.path.join(REPO, "build", "quality"), help="output folder (default %(default)s)")
    ap.add_argument("--fresh", action="store_true", help="render again even where a matching render exists")
    ap.add_argument("--no-plots", action="store_true")
    args = ap.parse_args(argv)

    fractions = sorted({float(f) for f in args.fractions.split(",") if f.strip()})
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    for v in variants:
        if v not in VARIANTS:
            ap.error(f"unknown variant '{v}': choose from {', '.join(VARIANTS)}")
    if not os.access(args.hardline, os.X_OK):
        print(f"run_quality: {args.hardline} not found; build it: cmake --build build -j2 --target hardline",
              file=sys.stderr)
        return 2
    scenes, notes = resolve_scenes(args.scenes, args.meshes)
    for n in notes:
        print("run_quality:", n, file=sys.stderr)
    if not scenes:
        print("run_quality: no scenes to run", file=sys.stderr)
        return 0

    os.makedirs(args.out, exist_ok=True)
    shading = ("--shading", args.shading, "--ao-samples", str(args.ao_samples))
    binary, sha = snapshot_binary(args.hardline, args.out)
    settings = RenderSettings(binary, sha, args.width, args.height, shading, args.threads)
    log = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    log(f"run_quality: {len(scenes)} scene(s) x {args.views} views x {len(fractions)} fractions x "
        f"{len(variants)} variants at {args.width}x{args.height} into {args.out}")
    t0 = time.monotonic()
    result = {
        "config": {"width": args.width, "height": args.height, "views": args.views, "distance": args.distance,
                   "fractions": fractions, "variants": variants, "shading": list(shading),
                   "hardline": args.hardline, "hardline_sha256": sha, "jobs": args.jobs,
                   "labels": {v: VARIANTS[v].label for v in variants},
                   "variant_args": {v: [VARIANTS[v].mode, *VARIANTS[v].args] for v in variants},
                   "metrics": {"ssim": "skimage structural_similarity, RGB, data_range 255, 7x7 window",
                               "aapd": "mean |ref - test| over pixels and channels, 0-255",
                               "flip": "flip_evaluator LDR mean, 67 ppd"}},
        "notes": notes,
        "scenes": {},
    }
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for scene in scenes:
            result["scenes"][slug_of(scene)] = run_scene(scene, args, settings, variants, fractions, pool, log)
    result["wall_s"] = time.monotonic() - t0
    result["mean"] = mean_over_scenes(result["scenes"], variants, fractions)
    key = f"{args.target_fraction:g}"
    result["targets"] = {slug: target_checks(s["variants"], key, args.ssim_margin, args.flip_ratio)
                         for slug, s in result["scenes"].items()}
    if key in result["mean"].get(variants[0], {}):
        result["rankings"] = {slug: {m: ranking(s["variants"], key, m) for m in metrics.METRICS}
                              for slug, s in [*result["scenes"].items(), ("mean", {"variants": result["mean"]})]}
    with open(os.path.join(args.out, "quality.json"), "w") as f:
        json.dump(result, f, indent=1)
    text = report(result, key, args) if key in result["mean"].get(variants[0], {}) else \
        f"(no table: --target-fraction {key} is not among --fractions)\n"
    with open(os.path.join(args.out, "summary.txt"), "w") as f:
        f.write(text)
    print(text, end="")
    if not args.no_plots:
        from plots import plot_all

        written = plot_all(result, {v: VARIANTS[v].label for v in variants}, args.out)
        log(f"run_quality: wrote {len(written)} plots, quality.json and summary.txt into {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
