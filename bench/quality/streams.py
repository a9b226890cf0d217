"""Quality against the guaranteed frame rate on warm streams (paper Figs. 6 and 8), shared by
run_fig6.py (meshes) and run_fig8.py (volumes), which only pick the scenes and defaults.

For each scene, each frame rate F and each mode (adaptive, subsample) one `hardline-bench
deadline` run: an orbit camera path of --frames warm frames paced at F fps with --deadline-ms
1000/F, saving every --save-every'th displayed frame (lossless PNG, before the stream's JPEG)
and, after the timed run, the full-quality render of the same camera (DIR/s0_fNNNN.png and
DIR/s0_fNNNN_full.png; the bench times the latter as full_frame_ms). Every saved frame is
scored against its full render (metrics.py: SSIM, AAPD, FLIP). A single cold CLI frame is not
what a stream shows (no warm caches, no reserve learnt from earlier frames), hence the bench.

A run is reused when its folder holds the same command line and binary (sha256) and all its
frames; --fresh runs it again. Runs go one after another: the deadline is real time, a second
one would steal its cores. With --repeats N each stream runs N times (folders _r1.._rN-1
beside the first), the modes taking turns, and a cell is the median over its runs.
"""
from __future__ import annotations

import argparse
import glob
import json
import os
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import metrics  # noqa: E402
from render import snapshot_binary  # noqa: E402
from run_quality import REPO, slug_of  # noqa: E402

# The streams of each scene and rate: "reuse" is the adaptive method with sample reuse across
# frames (hardline-bench deadline --reuse on, what served streams do), "adaptive" the same
# without (each frame from nothing), "subsample" regular subsampling at the same deadline.
MODES = ("reuse", "adaptive", "subsample")
BENCH_MODE = {"reuse": ("adaptive", "on"), "adaptive": ("adaptive", "off"), "subsample": ("subsample", "off")}


def modes_of(args) -> tuple[str, ...]:
    """The modes a run compares: all of MODES, or without "reuse" for --reuse off."""
    return MODES if getattr(args, "reuse", "on") == "on" else tuple(m for m in MODES if m != "reuse")
# hardline-bench deadline's camera path (bench/deadline_bench.cpp): session 0, frame i of N at
# azimuth 360 i / N, elevation 20, distance 2.5 bounding radii.
ORBIT = "azimuth 360*i/frames, elevation 20, distance 2.5"
# What the bench loads as a volume (kernels/scene/load_scene.cpp); only those take --tf.
VOLUME_EXTS = (".vdb",)


@dataclass(frozen=True)
class Figure:
    """What tells one front-end from the other: names, defaults and which metrics it plots."""
    name: str  # "fig8": the prefix of the output files (fig8.json) and of the messages (run_fig8:)
    label: str  # the paper's figure, "Fig. 8", for the report's heading
    kind: str  # "volumes" or "meshes", for the report's heading
    noun: str  # "volume(s)" or "mesh(es)", for the log
    fps: str  # default --fps
    ssim_min: float  # default --ssim-min, the SSIM asked for at --target-fps
    plot_metrics: tuple[str, ...]  # one NAME_METRIC.png each

    @property
    def prog(self) -> str:
        return f"run_{self.name}"


def parser(fig: Figure, doc: str, scene_options: Callable[[argparse.ArgumentParser], None]) -> argparse.ArgumentParser:
    """The options both front-ends share; scene_options(ap) adds the front-end's own (its scene
    folder, --scenes, for the volumes --tf), right after --bench so that --help lists them first."""
    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bench", default=os.path.join(REPO, "build", "bin", "hardline-bench"),
                    help="the hardline-bench binary (default %(default)s)")
    scene_options(ap)
    ap.add_argument("--fps", default=fig.fps, help="guaranteed frame rates (default %(default)s)")
    ap.add_argument("--width", type=int, default=1024)
    ap.add_argument("--height", type=int, default=768)
    ap.add_argument("--frames", type=int, default=60, help="frames per stream, one orbit (default %(default)s)")
    ap.add_argument("--save-every", type=int, default=10,
                    help="score every K-th frame against its full render (default %(default)s)")
    # The bench's SciVis look; passed always, so that a change of the bench's default changes no result.
    ap.add_argument("--ao-samples", type=int, default=16, help="AO rays per pixel (default %(default)s)")
    ap.add_argument("--threads", type=int, default=0, help="bench threads, 0: all cores (default %(default)s)")
    ap.add_argument("--admission", default="off", choices=["on", "off"],
                    help="admission control in the bench; on may refuse a stream, then nothing is rendered "
                         "(default %(default)s)")
    ap.add_argument("--target-fps", type=float, default=30.0, help="frame rate of the SSIM check (default %(default)s)")
    ap.add_argument("--ssim-min", type=float, default=fig.ssim_min,
                    help="SSIM the check asks for (default %(default)s)")
    ap.add_argument("--repeats", type=int, default=1,
                    help="run each stream N times, the modes taking turns, and score each cell by the "
                         "median over the runs: on a machine whose speed drifts, one slow moment then "
                         "does not decide a cell (default %(default)s)")
    ap.add_argument("--fresh", action="store_true", help="run every stream again, reusing nothing")
    ap.add_argument("--reuse", default="on", choices=["on", "off"],
                    help="on: also the streams with sample reuse across frames (mode 'reuse'), beside "
                         "today's adaptive and subsampling (default %(default)s)")
    ap.add_argument("--out", default=os.path.join(REPO, "build", f"quality-{fig.name}"),
                    help="output folder (default %(default)s)")
    return ap


def tf_of(scene: str, args) -> str | None:
    """The transfer function a scene's runs use: args.tf for a volume, None for a mesh (the
    bench ignores --tf there; leaving it out keeps mesh command lines free of it)."""
    return args.tf if args.tf and scene.lower().endswith(VOLUME_EXTS) else None


def bench_argv(binary: str, scene: str, fps: float, mode: str, args, run_dir: str) -> list[str]:
    tf = tf_of(scene, args)
    bench_mode, reuse = BENCH_MODE[mode]
    argv = [binary, "deadline", "--scene", scene, "--width", str(args.width), "--height", str(args.height),
            "--deadline-ms", f"{1000.0 / fps:.3f}", "--frames", str(args.frames), "--mode", bench_mode,
            "--reuse", reuse,
            *(["--tf", tf] if tf else []), "--ao-samples", str(args.ao_samples), "--admission", args.admission,
            "--save-frames", run_dir, "--save-every", str(args.save_every)]
    if args.threads > 0:
        argv += ["--threads", str(args.threads)]
    return argv


def saved_frames(args) -> list[int]:
    """The frame indices the bench saves (session 0): 0, K, 2K, ... below --frames."""
    return list(range(0, args.frames, args.save_every))


def frame_paths(run_dir: str, i: int) -> tuple[str, str]:
    return os.path.join(run_dir, f"s0_f{i:04d}.png"), os.path.join(run_dir, f"s0_f{i:04d}_full.png")


def parse_bench_json(stdout: str) -> dict:
    """The bench's JSON report: the object printed last on stdout."""
    start = stdout.find("{")
    if start < 0:
        raise ValueError("no JSON on stdout")
    return json.JSONDecoder().raw_decode(stdout[start:])[0]


def run_bench(binary: str, sha: str, scene: str, fps: float, mode: str, args, run_dir: str) -> dict:
    """One stream; returns {bench: the bench's JSON, wall_s, late_frames, reused}."""
    os.makedirs(run_dir, exist_ok=True)
    argv = bench_argv(binary, scene, fps, mode, args, run_dir)
    result_path, argv_path = os.path.join(run_dir, "bench.json"), os.path.join(run_dir, "argv.json")
    if not args.fresh and os.path.exists(result_path) and os.path.exists(argv_path):
        with open(argv_path) as f:
            saved = json.load(f)
        with open(result_path) as f:
            bench = json.load(f)
        images_ok = bench.get("sessions_admitted", 0) == 0 or all(
            os.path.exists(p) for i in saved_frames(args) for p in frame_paths(run_dir, i))
        if saved.get("argv") == argv and saved.get("sha256") == sha and images_ok:
            return {"bench": bench, "wall_s": saved.get("wall_s", 0.0), "late_frames": saved.get("late_frames", 0),
                    "reused": True}
    # A fresh run: no frame of an earlier run (another --frames, say) may be scored.
    for old in glob.glob(os.path.join(run_dir, "s*_f*.*")) + [result_path, argv_path]:
        if os.path.exists(old):
            os.remove(old)
    t0 = time.monotonic()
    proc = subprocess.run(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wall = time.monotonic() - t0
    with open(os.path.join(run_dir, "bench.stderr.txt"), "w") as f:
        f.write(proc.stderr)
    if proc.returncode != 0:
        raise RuntimeError(f"hardline-bench deadline failed ({proc.returncode}): {' '.join(argv)}\n"
                           f"{proc.stderr.strip()[-2000:]}")
    bench = parse_bench_json(proc.stdout)
    # The bench says on stderr why each late frame was late; count them here, the lines stay in the file.
    late = sum(1 for line in proc.stderr.splitlines() if line.startswith("late:"))
    with open(result_path, "w") as f:
        json.dump(bench, f, indent=1)
    with open(argv_path, "w") as f:
        json.dump({"argv": argv, "sha256": sha, "wall_s": wall, "late_frames": late}, f, indent=1)
    return {"bench": bench, "wall_s": wall, "late_frames": late, "reused": False}


def score_run(run_dir: str, args) -> list[dict]:
    """Each saved frame against its full render: [{frame, ssim, aapd, flip}]."""
    out = []
    for i in saved_frames(args):
        test, ref = frame_paths(run_dir, i)
        for p in (test, ref):
            if not os.path.exists(p):
                raise RuntimeError(f"hardline-bench did not write {p}")
        out.append({"frame": i, **metrics.compare(metrics.load_rgb8(ref), metrics.load_rgb8(test))})
    return out


def refusal_of(bench: dict) -> str | None:
    """Why admission control refused the session, or None when it ran."""
    if bench.get("sessions_admitted", 0) > 0:
        return None
    reasons = [r.get("reason", "") for r in bench.get("refused", [])]
    return "; ".join(r for r in reasons if r) or "no session admitted"


def run_dir_of(scene: str, fps: float, mode: str, args, repeat: int = 0) -> str:
    # The transfer function is part of a volume's folder, so runs with another --tf are kept too.
    # Repeat 0 keeps the folder it always had; later repeats get their own beside it.
    tf = tf_of(scene, args)
    return os.path.join(args.out, "runs", slug_of(scene), *([slug_of(tf)] if tf else []),
                        f"{fps:g}fps_{mode}" + (f"_r{repeat}" if repeat else ""))


def run_cell(binary: str, sha: str, scene: str, fps: float, mode: str, args, log, repeat: int = 0) -> dict:
    """One stream, run (or reused) and scored: its mean metrics, timings and the bench's JSON."""
    slug = slug_of(scene)
    run_dir = run_dir_of(scene, fps, mode, args, repeat)
    r = run_bench(binary, sha, scene, fps, mode, args, run_dir)
    bench = r["bench"]
    cell = {"run_dir": os.path.relpath(run_dir, args.out), "bench_wall_s": r["wall_s"], "reused": r["reused"],
            "late_frames": r["late_frames"], "refused": refusal_of(bench), "bench": bench}
    if cell["refused"] is not None:
        log(f"  {slug} {fps:g} fps {mode}: admission control refused the session: {cell['refused']}")
        return {**cell, **{k: None for k in metrics.METRICS}, "within_deadline_1ms": None,
                "traced_fraction": None, "frame_ms": None, "stage_ms_p50": None, "full_frame_ms": None,
                "per_frame": []}
    per_frame = score_run(run_dir, args)
    cell.update({k: sum(p[k] for p in per_frame) / len(per_frame) for k in metrics.METRICS})
    cell.update({
        "within_deadline_1ms": bench["within_deadline_1ms"],
        "traced_fraction": bench["traced_fraction"]["mean"],
        "traced_fraction_min": bench["traced_fraction"]["min"],
        "frame_ms": bench["frame_ms"],
        "stage_ms_p50": bench.get("stage_ms_p50"),
        # {p50, max}; absent from a bench that predates it (then the scene's full_frame_ms is None).
        "full_frame_ms": bench.get("full_frame_ms"),
        "per_frame": per_frame,
    })
    took = "reused" if r["reused"] else f"bench {r['wall_s']:.0f} s"
    log(f"  {slug} {fps:g} fps {mode:>9}: SSIM {cell['ssim']:.4f} FLIP {cell['flip']:.4f}, "
        f"object SSIM {cell['ssim_object']:.4f} FLIP {cell['flip_object']:.4f}, "
        f"{100 * cell['within_deadline_1ms']:.0f} % in time, p99 {cell['frame_ms']['p99']:.1f} ms, "
        f"traced {cell['traced_fraction']:.3f}, full {(cell['full_frame_ms'] or {}).get('p50', float('nan')):.1f} ms "
        f"({took})")
    return cell


def same_references(cells: list[dict], args, out_dir: str) -> dict:
    """Whether every run of a scene rendered the same full-quality references (same camera path)."""
    base, differ = None, []
    for c in cells:
        if c["refused"] is not None:
            continue
        run_dir = os.path.join(out_dir, c["run_dir"])
        refs = [metrics.load_rgb8(frame_paths(run_dir, i)[1]) for i in saved_frames(args)]
        if base is None:
            base = refs
        elif any(not np.array_equal(a, b) for a, b in zip(base, refs)):
            differ.append(c["run_dir"])
    return {"identical": not differ, "differ": differ}


def median_cell(runs: list[dict]) -> dict:
    """Repeats of one stream as one cell: each metric the median over the runs that rendered,
    timings and the bench's JSON from the run whose SSIM is the median, within_deadline_1ms the
    worst run's (the check is on every frame), and each run's summary under `repeats`."""
    if len(runs) == 1:
        return runs[0]
    done = [r for r in runs if r["refused"] is None]
    if not done:
        return {**runs[0], "repeats": [{"refused": r["refused"]} for r in runs]}
    by_ssim = sorted(done, key=lambda r: r["ssim"])
    cell = dict(by_ssim[(len(by_ssim) - 1) // 2])
    for k in metrics.METRICS:
        cell[k] = statistics.median(r[k] for r in done)
    cell["traced_fraction"] = statistics.median(r["traced_fraction"] for r in done)
    cell["within_deadline_1ms"] = min(r["within_deadline_1ms"] for r in done)
    cell["late_frames"] = sum(r["late_frames"] for r in done)
    cell["repeats"] = [{"run_dir": r["run_dir"], "refused": r["refused"],
                        **{k: r.get(k) for k in (*metrics.METRICS, "traced_fraction", "within_deadline_1ms")}}
                       for r in runs]
    return cell


def run_scene(binary: str, sha: str, scene: str, args, rates: list[float], log) -> dict:
    """All streams of one scene, one after another (the deadline is real time); with --repeats
    the modes take turns, so that both see the machine's slow and fast moments alike."""
    repeats = max(1, args.repeats)
    modes = modes_of(args)
    cells = {}
    for f in rates:
        runs = {m: [] for m in modes}
        for k in range(repeats):
            for m in modes:
                runs[m].append(run_cell(binary, sha, scene, f, m, args, log, k))
        cells[f"{f:g}"] = {m: median_cell(runs[m]) for m in modes}
    flat = [c for cell in cells.values() for c in cell.values()]
    full = [c["full_frame_ms"]["p50"] for c in flat if c["full_frame_ms"]]
    return {
        "scene": scene,
        "tf": tf_of(scene, args),
        # Every run renders the same references; the median of the runs' medians is the scene's.
        "full_frame_ms": statistics.median(full) if full else None,
        "full_frame_ms_max": max(c["full_frame_ms"]["max"] for c in flat if c["full_frame_ms"]) if full else None,
        "references": same_references(flat, args, args.out),
        "fps": cells,
    }


def beats(cell: dict) -> dict:
    """Adaptive against subsampling at one frame rate (mean over the saved frames).

    A win is strict: SSIM higher and FLIP lower. The one tie that passes is where both modes
    show the full render itself (AAPD and FLIP exactly 0 for both: the full frame fits the
    deadline and both trace every pixel), where nothing can be above the other; it is
    reported as such ("full render in both"), never as a win. Any other tie fails.
    """
    a, s = cell["adaptive"], cell["subsample"]
    if a["ssim"] is None or s["ssim"] is None:
        return {"ssim_gain": None, "flip_ratio": None, "pass": False, "full_render_tie": False}
    full_tie = all(m["aapd"] == 0 and m["flip"] == 0 for m in (a, s))
    return {"ssim_gain": a["ssim"] - s["ssim"],
            "flip_ratio": a["flip"] / s["flip"] if s["flip"] > 0 else (1.0 if a["flip"] == 0 else float("inf")),
            "pass": bool(full_tie or (a["ssim"] > s["ssim"] and a["flip"] < s["flip"])),
            "full_render_tie": full_tie}


def reuse_gain(cell: dict) -> dict | None:
    """Sample reuse against today's adaptive frames at one frame rate, on the object alone:
    the object-only SSIM gained and the object-only FLIP's ratio. None without both modes."""
    r, a = cell.get("reuse"), cell.get("adaptive")
    if not r or not a or r["ssim_object"] is None or a["ssim_object"] is None:
        return None
    return {"ssim_object_gain": r["ssim_object"] - a["ssim_object"],
            "flip_object_ratio": r["flip_object"] / a["flip_object"] if a["flip_object"] > 0 else None}


def summarize(scenes: dict, rates: list[float], target_fps: float, ssim_min: float) -> dict:
    """The two checks: SSIM >= ssim_min at target_fps, and adaptive beating subsampling at every fps."""
    key = f"{target_fps:g}"
    per_scene = {}
    modes = [m for m in MODES if any(m in cell for s in scenes.values() for cell in s["fps"].values())]
    for slug, s in scenes.items():
        at = s["fps"].get(key)  # None: --target-fps is not among --fps
        per_fps = {f: beats(cell) for f, cell in s["fps"].items()}
        per_scene[slug] = {
            "ssim_at_target": {m: at[m]["ssim"] for m in modes} if at else None,
            "ssim_object_at_target": {m: at[m]["ssim_object"] for m in modes} if at else None,
            "ssim_pass": {m: at[m]["ssim"] is not None and bool(at[m]["ssim"] >= ssim_min) for m in modes}
            if at else None,
            "adaptive_vs_subsample": per_fps,
            "reuse_vs_adaptive": {f: reuse_gain(cell) for f, cell in s["fps"].items()},
            "adaptive_beats_subsample": all(b["pass"] for b in per_fps.values()),
        }
    measured = [p for p in per_scene.values() if p["ssim_pass"] is not None]
    return {
        "target_fps": target_fps,
        "ssim_min": ssim_min,
        "fps": rates,
        "scenes": per_scene,
        "modes": modes,
        "all_ssim_pass": {m: all(p["ssim_pass"][m] for p in measured) for m in modes} if measured else None,
        "all_adaptive_beats_subsample": all(p["adaptive_beats_subsample"] for p in per_scene.values()),
    }


def report(fig: Figure, result: dict) -> str:
    cfg, summ = result["config"], result["summary"]
    w = max([16, *map(len, result["scenes"])])  # the mesh names are longer than the volumes'
    tf = f"tf {cfg['tf']}, " if cfg["tf"] else ""
    lines = [f"hardline {fig.label} ({fig.kind}, hardline-bench deadline streams): {cfg['width']}x{cfg['height']}, "
             f"{cfg['frames']}-frame streams"
             f"{' x' + str(cfg['repeats']) + ' (medians)' if cfg.get('repeats', 1) > 1 else ''}, "
             f"{len(cfg['saved_frames'])} frames scored (every {cfg['save_every']}), "
             f"{tf}admission {cfg['admission']}, wall {result['wall_s']:.0f} s", "",
             f"{'scene':<{w}} {'full ms':>8} {'fps':>5} {'mode':>10} {'SSIM':>7} {'AAPD':>7} {'FLIP':>7} "
             f"{'objSSIM':>7} {'objFLIP':>7} {'traced':>7} {'reused':>7} {'in 1ms':>7} {'p99 ms':>7}"]
    modes = summ["modes"]
    for slug, s in result["scenes"].items():
        first = True
        for f, cell in s["fps"].items():
            for mode in modes:
                c = cell[mode]
                full = f"{s['full_frame_ms']:8.1f}" if s["full_frame_ms"] is not None else f"{'-':>8}"
                head = f"{slug:<{w}} {full}" if first else f"{'':<{w}} {'':>8}"
                first = False
                if c["refused"] is not None:
                    lines.append(f"{head} {f:>5} {mode:>10} refused by admission control: {c['refused']}")
                    continue
                reused = c["bench"].get("reused_fraction_p50", 0.0)
                lines.append(f"{head} {f:>5} {mode:>10} {c['ssim']:7.4f} {c['aapd']:7.3f} {c['flip']:7.4f} "
                             f"{c['ssim_object']:7.4f} {c['flip_object']:7.4f} "
                             f"{c['traced_fraction']:7.3f} {reused:7.3f} {c['within_deadline_1ms']:7.2f} "
                             f"{c['frame_ms']['p99']:7.1f}")
        if not s["references"]["identical"]:
            lines.append(f"   warning: {slug}'s references differ between runs: {', '.join(s['references']['differ'])}")
    ok = lambda b: "PASS" if b else "FAIL"  # noqa: E731
    lines += ["", f"== at {summ['target_fps']:g} fps: SSIM >= {summ['ssim_min']:.2f} against the full render "
              "(mean over the saved frames)"]
    for slug, p in summ["scenes"].items():
        if p["ssim_pass"] is None:
            lines.append(f"   {slug:<{w}} not measured ({summ['target_fps']:g} is not among --fps)")
            continue
        lines.append(f"   {slug:<{w}} " + "   ".join(
            f"{m} {p['ssim_at_target'][m]:.4f} {ok(p['ssim_pass'][m])}" if p["ssim_at_target"][m] is not None
            else f"{m} refused FAIL" for m in modes))
    if summ["all_ssim_pass"] is not None:
        lines.append(f"   {'all scenes':<{w}} " + "   ".join(f"{m} {ok(summ['all_ssim_pass'][m])}" for m in modes))
    lines += ["", "== adaptive beats subsample at every fps (SSIM higher and FLIP lower; where both show the "
              "full render itself, nothing can be higher: 'full render in both')"]
    for slug, p in summ["scenes"].items():
        detail = "; ".join(f"{f} fps: full render in both" if b.get("full_render_tie")
                           else f"{f} fps: SSIM {b['ssim_gain']:+.4f}, FLIP x{b['flip_ratio']:.3f}"
                           if b["ssim_gain"] is not None else f"{f} fps: refused"
                           for f, b in p["adaptive_vs_subsample"].items())
        lines.append(f"   {slug:<{w}} {ok(p['adaptive_beats_subsample'])}  ({detail})")
    lines.append(f"   {'all scenes':<{w}} {ok(summ['all_adaptive_beats_subsample'])}")
    if "reuse" in modes:
        lines += ["", "== sample reuse against today's adaptive frames, on the object alone"]
        for slug, p in summ["scenes"].items():
            lines.append(f"   {slug:<{w}} " + "; ".join(
                f"{f} fps: SSIM {g['ssim_object_gain']:+.4f}, FLIP x{g['flip_object_ratio']:.3f}" if g and
                g["flip_object_ratio"] is not None else f"{f} fps: -" for f, g in p["reuse_vs_adaptive"].items()))
    return "\n".join(lines) + "\n"


def plot(result: dict, metric: str, path: str) -> None:
    """The metric against the frame rate: one colour per scene, one line style per mode."""
    from plots import STYLE, TITLES  # first: plots picks the Agg backend (no display needed)

    import matplotlib.pyplot as plt

    cfg = result["config"]
    fig, ax = plt.subplots(figsize=(7.5, 4.8), dpi=110)
    for i, (slug, s) in enumerate(result["scenes"].items()):
        colour = f"C{i}"  # one colour per scene, the mode's line style from Fig. 5
        for j, mode in enumerate(result["summary"]["modes"]):
            pts = [(float(f), cell[mode][metric]) for f, cell in s["fps"].items() if cell[mode][metric] is not None]
            if not pts:
                continue
            style = {**STYLE[mode], "color": colour}
            # The full frame's time tells at which rates the deadline bites (full ms > 1000 / fps).
            full = f" (full {s['full_frame_ms']:.0f} ms)" if s["full_frame_ms"] is not None else ""
            label = f"{slug}{full}, {mode}" if j == 0 else f"{slug}, {mode}"
            ax.plot([p[0] for p in pts], [p[1] for p in pts], label=label, **style)
    ax.set_xticks(cfg["fps"])  # ticks on the rates measured, not matplotlib's round numbers
    ax.set_xlabel("guaranteed frame rate (fps)")
    ax.set_ylabel(metric.upper())
    tf = f", tf {cfg['tf']}" if cfg["tf"] else ""
    ax.set_title(f"{TITLES[metric]} against the full render, hardline-bench deadline streams\n"
                 f"{cfg['width']}x{cfg['height']}{tf}, mean over {len(cfg['saved_frames'])} frames "
                 f"of a {cfg['frames']}-frame orbit", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def config_of(args, rates: list[float], sha: str) -> dict:
    """What fig*.json records of the options, and what its fields mean."""
    return {"width": args.width, "height": args.height, "frames": args.frames, "save_every": args.save_every,
            "saved_frames": saved_frames(args), "orbit": ORBIT, "fps": rates, "tf": args.tf,
            "ao_samples": args.ao_samples, "threads": args.threads, "admission": args.admission,
            "reuse": args.reuse, "modes": list(modes_of(args)),
            "bench": args.bench, "bench_sha256": sha, "repeats": max(1, args.repeats),
            "deadline_ms": {f"{f:g}": 1000.0 / f for f in rates},
            "metrics": "mean over the saved frames of SSIM/AAPD/FLIP of the displayed frame (PNG) "
                       "against the full render of the same camera; ssim_object and flip_object over the "
                       "object alone (metrics.object_mask)",
            "full_frame_ms": "render_full of the saved frames' cameras after the timed run; per scene "
                             "the median of the runs' full_frame_ms.p50",
            "within_deadline_1ms": "share of the stream's frames done within deadline + 1 ms "
                                   "(with repeats: the worst run's; the metrics are medians over the runs)",
            # A volume frame does not trace the background around the volume, so a finished
            # adaptive frame can show a share well below 1.
            "traced_fraction": "stream mean of pixels traced / all pixels"}


def main(fig: Figure, args, resolve: Callable[[argparse.Namespace], tuple[list[str], list[str]]]) -> int:
    """Runs a front-end's parsed options: resolve(args) gives (scene paths, notes on those skipped).
    args.tf is the volumes' transfer function, None where the front-end has no --tf."""
    if not os.access(args.bench, os.X_OK):
        print(f"{fig.prog}: {args.bench} not found; build it: cmake --build build -j2 --target hardline-bench",
              file=sys.stderr)
        return 2
    if args.frames < 1 or args.save_every < 1 or args.repeats < 1:
        print(f"{fig.prog}: --frames, --save-every and --repeats must be positive", file=sys.stderr)
        return 2
    scenes, notes = resolve(args)
    for n in notes:
        print(f"{fig.prog}:", n, file=sys.stderr)
    if not scenes:
        print(f"{fig.prog}: no scenes to run", file=sys.stderr)
        return 1
    rates = sorted({float(f) for f in args.fps.split(",") if f.strip()})
    os.makedirs(args.out, exist_ok=True)
    # A private copy of the binary: a rebuild of build/ during the run must not change it.
    binary, sha = snapshot_binary(args.bench, args.out, "hardline-bench")
    log = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    tf = f"tf {args.tf}, " if args.tf else ""
    log(f"{fig.prog}: {len(scenes)} {fig.noun} x {len(rates)} fps x {len(modes_of(args))} modes, streams of {args.frames} "
        f"frames at {args.width}x{args.height}, {tf}admission {args.admission}, into {args.out}")
    t0 = time.monotonic()
    result = {
        "config": config_of(args, rates, sha),
        "notes": notes,
        "scenes": {slug_of(s): run_scene(binary, sha, s, args, rates, log) for s in scenes},
    }
    result["wall_s"] = time.monotonic() - t0
    result["summary"] = summarize(result["scenes"], rates, args.target_fps, args.ssim_min)
    with open(os.path.join(args.out, f"{fig.name}.json"), "w") as f:
        json.dump(result, f, indent=1)
    for metric in fig.plot_metrics:
        plot(result, metric, os.path.join(args.out, f"{fig.name}_{metric}.png"))
    print(report(fig, result), end="")
    return 0
