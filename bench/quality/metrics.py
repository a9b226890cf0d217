"""Image-quality metrics on what a viewer sees: 8-bit sRGB images against a reference.

SSIM (scikit-image, RGB, data range 255), AAPD (average absolute pixel difference over
all channels, 0-255; paper section 6) and LDR-FLIP (NVIDIA's flip-evaluator, default
viewing conditions, 67 pixels per degree). All take HxWx3 uint8 arrays; `compare` works
on any image pair, so other experiments (quality against a deadline, paper Fig. 6) reuse it.

The object-only scores (`ssim_object`, `flip_object`) leave out the background, which both
an adaptive frame and regular subsampling get right and which is three quarters of a mesh
frame at orbit distance: the mask is the reference's pixels whose colour is not its most
common one (the background), dilated by 8 pixels; `ssim_object` is the mean of the SSIM
map (Gaussian window, sigma 1.5) over the mask, `flip_object` the mean of the FLIP error
map over it. A reference with no background scores its whole frame.

    python3 bench/quality/metrics.py --self-test
    python3 bench/quality/metrics.py REF.png TEST.png
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

METRICS = ("ssim", "aapd", "flip", "ssim_object", "flip_object")
# For the plots and tables: True where a larger value is better.
HIGHER_IS_BETTER = {"ssim": True, "aapd": False, "flip": False, "ssim_object": True, "flip_object": False}
OBJECT_DILATION_PX = 8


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


def flip_map(ref: np.ndarray, test: np.ndarray) -> tuple[float, np.ndarray]:
    """The mean FLIP error and its HxW map."""
    import flip_evaluator

    _check(ref, test)
    r = np.ascontiguousarray(ref, dtype=np.float32) / 255.0
    t = np.ascontiguousarray(test, dtype=np.float32) / 255.0
    error, mean, _ = flip_evaluator.evaluate(r, t, "LDR", inputsRGB=True, applyMagma=False)
    error = np.asarray(error)
    return float(mean), error.reshape(ref.shape[0], ref.shape[1], -1)[..., 0]


def flip(ref: np.ndarray, test: np.ndarray) -> float:
    return flip_map(ref, test)[0]


def object_mask(ref: np.ndarray) -> np.ndarray:
    """HxW bool: the reference's pixels that are not its most common colour, dilated by
    OBJECT_DILATION_PX (the whole frame when nothing is left)."""
    from scipy import ndimage

    flat = ref.reshape(-1, 3)
    colours, counts = np.unique(flat, axis=0, return_counts=True)
    mask = np.any(ref != colours[np.argmax(counts)], axis=2)
    if not mask.any():
        return np.ones(ref.shape[:2], dtype=bool)
    return ndimage.binary_dilation(mask, iterations=OBJECT_DILATION_PX)


def ssim_map(ref: np.ndarray, test: np.ndarray) -> np.ndarray:
    """HxW: the SSIM map (Gaussian window, sigma 1.5), averaged over the channels."""
    from skimage.metrics import structural_similarity

    _check(ref, test)
    _, full = structural_similarity(ref, test, channel_axis=-1, data_range=255, gaussian_weights=True, sigma=1.5,
                                    use_sample_covariance=False, full=True)
    return full.mean(axis=2)


def compare(ref: np.ndarray, test: np.ndarray) -> dict[str, float]:
    mask = object_mask(ref)
    flip_mean, flip_error = flip_map(ref, test)
    return {"ssim": ssim(ref, test), "aapd": aapd(ref, test), "flip": flip_mean,
            "ssim_object": float(ssim_map(ref, test)[mask].mean()), "flip_object": float(flip_error[mask].mean())}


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
    if abs(same["ssim_object"] - 1.0) > 1e-9 or abs(same["flip_object"]) > 1e-7:
        failures.append(f"identical images: object-only {same['ssim_object']}, {same['flip_object']}")
    # An object on a flat background: an error on the background counts in the whole frame,
    # not on the object; one on the object counts more there than in the whole frame.
    scene = np.full((64, 96, 3), 40, dtype=np.uint8)
    scene[20:40, 30:60] = rng.integers(80, 200, size=(20, 30, 3), dtype=np.uint8)
    m = object_mask(scene)  # the 20x30 object grown by 8 pixels (4-connected steps: a diamond)
    if not (m[20:40, 22:68].all() and m[12:48, 30:60].all() and not m[:12].any() and not m[48:].any()
            and not m[:, :22].any() and not m[:, 68:].any()):
        failures.append("object mask: not the object dilated by 8 pixels")
    off_object = scene.copy()
    off_object[0:8, 0:8] = 200
    on_object = scene.copy()
    on_object[25:33, 40:48] = 250
    far, near = compare(scene, off_object), compare(scene, on_object)
    if not (far["flip_object"] < 1e-7 and far["flip"] > 0 and near["flip_object"] > near["flip"]):
        failures.append(f"object-only FLIP: background error {far}, object error {near}")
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
