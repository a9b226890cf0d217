"""Image-quality metrics on what a viewer sees: 8-bit sRGB images against a reference.

SSIM (scikit-image, RGB, data range 255), AAPD (average absolute pixel difference over
all channels, 0-255; paper section 6) and LDR-FLIP (NVIDIA's flip-evaluator, default
viewing conditions, 67 pixels per degree). All take HxWx3 uint8 arrays; `compare` works
on any image pair, so other experiments (quality against a deadline, paper Fig. 6) reuse it.

    python3 bench/quality/metrics.py --self-test
    python3 bench/quality/metrics.py REF.png TEST.png
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

METRICS = ("ssim", "aapd", "flip")
# For the plots and tables: True where a larger value is better.
HIGHER_IS_BETTER = {"ssim": True, "aapd": False, "flip": False}


def load_rgb8(path: str) -> np.ndarray:
    """An image file as HxWx3 uint8 (alpha dropped, grey expanded)."""
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"), dtype=np.uint8)


def _check(ref: np.ndarray, test: np.ndarray) -> None:
    if ref.shape != test.shape:
        raise ValueError(f"image sizes differ: {ref.shape} vs {test.shape}")
    if ref.ndim != 3 or ref.shape[2] != 3:
        raise ValueError(f"expected HxWx3 images, got {ref.shape}")
    if ref.dtype != np.uint8 or test.dtype != np.uint8:
        raise ValueError("expected uint8 (8-bit sRGB) images")


def ssim(ref: np.ndarray, test: np.ndarray) -> float:
    from skimage.metrics import structural_similarity

    _check(ref, test)
    return float(structural_similarity(ref, test, channel_axis=-1, data_range=255))


def aapd(ref: np.ndarray, test: np.ndarray) -> float:
    _check(ref, test)
    return float(np.mean(np.abs(ref.astype(np.int16) - test.astype(np.int16))))


def flip(ref: np.ndarray, test: np.ndarray) -> float:
    import flip_evaluator

    _check(ref, test)
    r = np.ascontiguousarray(ref, dtype=np.float32) / 255.0
    t = np.ascontiguousarray(test, dtype=np.float32) / 255.0
    _, mean, _ = flip_evaluator.evaluate(r, t, "LDR", inputsRGB=True, applyMagma=False)
    return float(mean)


def compare(ref: np.ndarray, test: np.ndarray) -> dict[str, float]:
    return {"ssim": ssim(ref, test), "aapd": aapd(ref, test), "flip": flip(ref, test)}


def self_test() -> int:
    rng = np.random.default_rng(7)
    img = rng.integers(0, 256, size=(64, 80, 3), dtype=np.uint8)
    same = compare(img, img.copy())
    failures = []
    if abs(same["ssim"] - 1.0) > 1e-9:
        failures.append(f"identical images: SSIM {same['ssim']} != 1")
    if same["aapd"] != 0.0:
        failures.append(f"identical images: AAPD {same['aapd']} != 0")
    if abs(same["flip"]) > 1e-7:
        failures.append(f"identical images: FLIP {same['flip']} != 0")
    # A brightness shift by 10 on pixels that cannot clip: AAPD exactly 10.
    base = rng.integers(20, 230, size=(48, 64, 3), dtype=np.uint8)
    shifted = (base + 10).astype(np.uint8)
    if aapd(base, shifted) != 10.0:
        failures.append(f"shift by 10: AAPD {aapd(base, shifted)} != 10")
    # One channel shifted by 24 on a quarter of the pixels: AAPD = 24 / 3 / 4 = 2.
    part = base.copy()
    part[:24, :32, 1] += 24
    if aapd(base, part) != 2.0:
        failures.append(f"partial shift: AAPD {aapd(base, part)} != 2")
    # Worse images score worse on every metric.
    noisy = np.clip(base.astype(int) + rng.integers(-40, 41, size=base.shape), 0, 255).astype(np.uint8)
    mild = np.clip(base.astype(int) + rng.integers(-5, 6, size=base.shape), 0, 255).astype(np.uint8)
    a, b = compare(base, mild), compare(base, noisy)
    if not (a["ssim"] > b["ssim"] and a["aapd"] < b["aapd"] and a["flip"] < b["flip"]):
        failures.append(f"ordering: mild {a} should beat noisy {b}")
    for f in failures:
        print("FAIL:", f)
    print("metrics self-test:", "FAIL" if failures else "ok")
    return 1 if failures else 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--self-test", action="store_true", help="check the metrics on synthetic images")
    ap.add_argument("images", nargs="*", help="REF TEST: print the metrics of TEST against REF")
    args = ap.parse_args(argv)
    if args.self_test:
        return self_test()
    if len(args.images) != 2:
        ap.error("give --self-test or two images REF TEST")
    print(compare(load_rgb8(args.images[0]), load_rgb8(args.images[1])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
