"""Rendering driver: runs `hardline render` for one (scene, view, variant, ray fraction).

A variant is a named set of render options (`Variant`); `VARIANTS` holds those of paper
Fig. 5: the full reference, regular subsampling, the fractal pattern alone, the adaptive
method with all feature types, and the adaptive method with one type alone. Quality
against a guaranteed frame rate (paper Figs. 6 and 8) is measured on warm hardline-bench
streams instead (streams.py), which take only snapshot_binary from here.

Every render writes NAME.png and NAME.stats.json (hardline's --stats); NAME.argv.json
records the command line, so a later run with the same options reuses the render.
"""
from __future__ import annotations

import json
import hashlib
import os
import shutil
import subprocess
import time
from dataclasses import dataclass, field

FEATURE_TYPES = ("contours", "silhouettes", "suggestive", "highlights", "ridges", "valleys")


@dataclass(frozen=True)
class Variant:
    name: str
    mode: str  # hardline --mode
    args: tuple[str, ...] = ()  # further options
    label: str = ""  # for plots

    @property
    def uses_budget(self) -> bool:
        return self.mode != "full"


def _only(feature: str) -> Variant:
    spec = ",".join(f"{t}={1 if t == feature else 0}" for t in FEATURE_TYPES)
    return Variant(feature, "adaptive", ("--features", spec), f"{feature} alone")


REFERENCE = Variant("full", "full", (), "full render")
VARIANTS: dict[str, Variant] = {
    v.name: v
    for v in [
        Variant("subsample", "subsample", (), "regular subsampling"),
        Variant("pattern", "pattern", (), "pattern alone"),
        Variant("adaptive", "adaptive", (), "all features (adaptive)"),
        *[_only(t) for t in FEATURE_TYPES],
    ]
}


@dataclass(frozen=True)
class View:
    azimuth: float
    elevation: float
    distance: float

    @property
    def orbit(self) -> str:
        return f"{self.azimuth:g},{self.elevation:g},{self.distance:g}"


def orbit_views(n: int, distance: float = 2.2, elevations: tuple[float, ...] = (15.0, 20.0, 25.0)) -> list[View]:
    """n azimuths evenly spaced around the scene, elevation cycling through 15-25 degrees."""
    return [View(round(360.0 * k / n + 10.0, 3), elevations[k % len(elevations)], distance) for k in range(n)]


@dataclass
class RenderSettings:
    hardline: str
    hardline_sha256: str = ""  # renders made by another binary are not reused
    width: int = 512
    height: int = 384
    shading: tuple[str, ...] = ("--shading", "scivis", "--ao-samples", "16")
    threads: int = 0  # 0: hardline's default (all cores)
    extra: tuple[str, ...] = ()


def snapshot_binary(hardline: str, out_dir: str, name: str = "hardline") -> tuple[str, str]:
    """Copies the hardline binary (or another, e.g. hardline-bench, saved as out_dir/bin/name)
    into out_dir/bin, so that a rebuild during a long run changes neither the binary under way
    nor the results; returns (path, sha256)."""
    with open(hardline, "rb") as f:
        sha = hashlib.sha256(f.read()).hexdigest()
    os.makedirs(os.path.join(out_dir, "bin"), exist_ok=True)
    dst = os.path.join(out_dir, "bin", name)
    tmp = dst + ".tmp"
    shutil.copy2(hardline, tmp)
    os.replace(tmp, dst)
    return dst, sha


@dataclass
class RenderResult:
    image: str
    stats: dict
    wall_s: float
    reused: bool
    argv: list[str] = field(default_factory=list)

    @property
    def rays(self) -> int:
        """Primary rays traced (= pixels traced); the x axis of paper Fig. 5."""
        return int(self.stats["rays"]["primary"])


def render(settings: RenderSettings, scene: str, view: View, variant: Variant, fraction: float | None,
           out_dir: str, reuse: bool = True) -> RenderResult:
    os.makedirs(out_dir, exist_ok=True)
    name = variant.name if fraction is None else f"{variant.name}_{fraction:g}"
    base = os.path.join(out_dir, name)
    image, stats_path, argv_path = base + ".png", base + ".stats.json", base + ".argv.json"
    argv = [settings.hardline, "render", "--scene", scene, "--width", str(settings.width), "--height",
            str(settings.height), "--orbit", view.orbit, *settings.shading, "--mode", variant.mode, *variant.args]
    if fraction is not None:
        argv += ["--rays", f"{fraction:g}"]
    if settings.threads > 0:
        argv += ["--threads", str(settings.threads)]
    argv += [*settings.extra, "--out", image, "--stats", stats_path, "--quiet"]
    if reuse and all(os.path.exists(p) for p in (image, stats_path, argv_path)):
        with open(argv_path) as f:
            saved = json.load(f)
        if saved.get("argv") == argv and saved.get("hardline_sha256") == settings.hardline_sha256:
            with open(stats_path) as f:
                return RenderResult(image, json.load(f), saved.get("wall_s", 0.0), True, argv)
    t0 = time.monotonic()
    proc = subprocess.run(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wall = time.monotonic() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"hardline render failed ({proc.returncode}): {' '.join(argv)}\n{proc.stderr.strip()}")
    with open(stats_path) as f:
        stats = json.load(f)
    with open(argv_path, "w") as f:
        json.dump({"argv": argv, "hardline_sha256": settings.hardline_sha256, "wall_s": wall}, f, indent=1)
    return RenderResult(image, stats, wall, False, argv)
