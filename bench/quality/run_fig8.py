#!/usr/bin/env python3
"""Paper Fig. 8: quality against the guaranteed frame rate on CT volumes, adaptive vs regular subsampling.

Measures streams, not single frames: for each volume, each frame rate F in --fps and each mode
(adaptive, subsample) it runs `hardline-bench deadline` once, an orbit camera path of --frames
warm frames paced at F fps with --deadline-ms 1000/F, saving every --save-every'th displayed
frame (lossless PNG, before the stream's JPEG) and, after the timed run, the full-quality render
of the same camera (whose time is the bench's full_frame_ms). Each saved frame is compared with
its full render (SSIM, AAPD, FLIP). The camera path depends only on --frames, so both modes are
scored against the same references. Every run uses the transfer function --tf and, by default,
--admission off (admission control would refuse sessions it deems too expensive, e.g. a
1024x768 volume at 30 fps, and then nothing is rendered; with --admission on its reason is
reported). Writes into --out:

  fig8.json                per scene: full_frame_ms (median of the runs' p50), and per fps and mode
                           the mean SSIM, AAPD, FLIP over the saved frames, within_deadline_1ms,
                           traced_fraction, frame_ms, stage_ms_p50, the bench's JSON; the summary
  fig8_{ssim,flip}.png     the metric against the frame rate, one line per scene and mode
  runs/SCENE/TF/Ffps_MODE/ each run's saved frames, references and bench output, reused by a
                           rerun with the same options and binary (--fresh runs again)

and prints the table and the summary: at --target-fps, is SSIM >= --ssim-min against the
full render, and does adaptive beat subsampling (SSIM higher and FLIP lower) at every fps.
Timings are this machine's: run it on quiet cores, the deadline is real time. The stream
machinery is streams.py's, shared with run_fig6.py (the same on the meshes).

    python3 bench/quality/run_fig8.py --out build/quality-fig8 [--tf ct-skin] [--fps 10,20,30]
"""
from __future__ import annotations

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import streams  # noqa: E402
from run_quality import REPO, resolve_scenes  # noqa: E402

DEFAULT_VOLUMES = os.path.normpath(os.path.join(REPO, "..", "shared", "data", "volumes"))
DEFAULT_SCENES = ("ct_head_pitch.vdb", "ct_engine.vdb", "ct_bonsai.vdb")
TF_PRESETS = ("ct-bone", "ct-skin", "ct-soft-tissue")  # hardline's; --tf also takes a JSON file
FIG = streams.Figure(name="fig8", label="Fig. 8", kind="volumes", noun="volume(s)", fps="10,20,30",
                     ssim_min=0.90, plot_metrics=("ssim", "flip", "ssim_object", "flip_object"))


def scene_options(ap) -> None:
    ap.add_argument("--volumes", default=DEFAULT_VOLUMES, help="folder of the shared volumes (default %(default)s)")
    ap.add_argument("--scenes", help="comma list of volume names in --volumes (with or without .vdb), paths, "
                    "or 'all' (every .vdb in --volumes); default: " + ",".join(DEFAULT_SCENES))
    ap.add_argument("--tf", default="ct-bone",
                    help=f"transfer function: {', '.join(TF_PRESETS)} or FILE.json (default %(default)s)")


def main(argv: list[str] | None = None) -> int:
    args = streams.parser(FIG, __doc__, scene_options).parse_args(argv)
    return streams.main(FIG, args, lambda a: resolve_scenes(a.scenes, a.volumes, DEFAULT_SCENES, (".vdb",)))


if __name__ == "__main__":
    sys.exit(main())
