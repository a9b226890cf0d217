#!/usr/bin/env python3
"""Paper Fig. 6: quality against the guaranteed frame rate on the meshes, adaptive vs regular subsampling.

Measures streams, not single frames (a cold `hardline render --deadline-ms` frame has no warm
caches and no reserve learnt from the frames before it, so it is not what a viewer sees): for
each mesh, each frame rate F in --fps and each mode (adaptive, subsample) it runs
`hardline-bench deadline` once, an orbit camera path of --frames warm frames paced at F fps with
--deadline-ms 1000/F, saving every --save-every'th displayed frame (lossless PNG, before the
stream's JPEG) and, after the timed run, the full-quality render of the same camera (whose time
is the bench's full_frame_ms). Each saved frame is compared with its full render (SSIM, AAPD,
FLIP). The camera path depends only on --frames, so both modes are scored against the same
references. By default every run has --admission off (admission control would refuse sessions
it deems too expensive, and then nothing is rendered; with --admission on its reason is
reported). Writes into --out:

  fig6.json                  per scene: full_frame_ms (median of the runs' p50), and per fps and
                             mode the mean SSIM, AAPD, FLIP over the saved frames,
                             within_deadline_1ms, traced_fraction, frame_ms, stage_ms_p50, the
                             bench's JSON; the summary
  fig6_{ssim,aapd,flip}.png  the metric against the frame rate, one line per scene and mode
  runs/SCENE/Ffps_MODE/      each run's saved frames, references and bench output, reused by a
                             rerun with the same options and binary (--fresh runs again)

and prints the table and the summary: at --target-fps, is SSIM >= --ssim-min against the
full render, and does adaptive beat subsampling (SSIM higher and FLIP lower) at every fps.
Timings are this machine's: run it on quiet cores, the deadline is real time. The stream
machinery is streams.py's, shared with run_fig8.py (the same on the CT volumes).

    python3 bench/quality/run_fig6.py --out build/quality-fig6 [--fps 10,15,20,30,45,60]
"""
from __future__ import annotations

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import metrics  # noqa: E402
import streams  # noqa: E402
from run_quality import DEFAULT_MESHES, DEFAULT_SCENES, resolve_scenes  # noqa: E402

FIG = streams.Figure(name="fig6", label="Fig. 6", kind="meshes", noun="mesh(es)", fps="10,15,20,30,45,60",
                     ssim_min=0.95, plot_metrics=metrics.METRICS)  # whole-frame SSIM, AAPD, FLIP and the object-only two


def scene_options(ap) -> None:
    ap.add_argument("--meshes", default=DEFAULT_MESHES, help="folder of the shared meshes (default %(default)s)")
    ap.add_argument("--scenes", help="comma list of mesh names in --meshes (with or without extension), paths, "
                    "builtin:default, or 'all' (every mesh in --meshes); default: " + ",".join(DEFAULT_SCENES))
    # streams reads args.tf for the volumes' --tf; meshes take none, so no --tf here.
    ap.set_defaults(tf=None)


def main(argv: list[str] | None = None) -> int:
    args = streams.parser(FIG, __doc__, scene_options).parse_args(argv)
    # run_quality's defaults: bunny, Buddha and stanford_dragon_res2 (the full dragon with --scenes all).
    return streams.main(FIG, args, lambda a: resolve_scenes(a.scenes, a.meshes))


if __name__ == "__main__":
    sys.exit(main())
