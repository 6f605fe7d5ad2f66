#!/usr/bin/env python3
"""How far a colour threshold can go on a simulated rig: the best F1 a per-pixel test of the
background likelihood (a uniform foreground density, which is what the fast mask thresholds)
can reach after a small clean-up (a median, or hysteresis by connected components), given the
exact noise-free background of every frame, and what a classifier that also knows each subject
pixel's exact colour reaches.

It needs two recordings of the same rig and seed: the rig as it is, and the same rig with
`noise_sigma = 0` (the simulator is deterministic, so that renders the same frames without the
sensor noise; the noise-free empty frames and the noise-free frames give the exact background,
shadows and illumination gain included).

    sed 's/^noise_sigma = .*/noise_sigma = 0.0/' rig-config/rigs/sim-4cam.toml > /tmp/clean.toml
    rigtrack record --out /tmp/noisy --frames 90
    rigtrack record --rig /tmp/clean.toml --out /tmp/clean --frames 90
    python3 benches/fast_mask_ceiling.py /tmp/noisy /tmp/clean --skip 30 --sigma 4

Frames before --skip are the empty room (the default rig's 30). Pixels are compared in YUV with
each pixel pair's shared chroma; --sigma is the sensor noise of the noisy recording.
"""
import argparse
import csv
import os

import cv2
import numpy as np


def load_yuv(path):
    """A recorded YUYV frame (PNG of grey+alpha pairs) as an H×W×3 float array of Y, U, V."""
    img = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    if img is None:
        raise SystemExit("cannot read %s" % path)
    if img.ndim == 3 and img.shape[2] == 4:
        img = np.dstack([img[:, :, 0], img[:, :, 3]])
    if img.ndim != 3 or img.shape[2] != 2:
        raise SystemExit("%s: not a YUYV frame (grey+alpha pairs)" % path)
    img = img.astype(np.float32)
    chroma = img[:, :, 1]
    u = np.repeat(chroma[:, 0::2], 2, axis=1)
    v = np.repeat(chroma[:, 1::2], 2, axis=1)
    return np.dstack([img[:, :, 0], u, v])


def f1(counts):
    tp, fp, fn = counts
    return 2 * tp / max(2 * tp + fp + fn, 1)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("noisy", help="recording of the rig as it is")
    ap.add_argument("clean", help="recording of the same rig and seed with noise_sigma = 0")
    ap.add_argument("--skip", type=int, default=30, help="frames of the empty scene")
    ap.add_argument("--sigma", type=float, default=4.0, help="sensor noise of the noisy recording")
    ap.add_argument("--step", type=int, default=1, help="use every STEP-th frame")
    args = ap.parse_args()
    cams = sorted(d for d in os.listdir(args.noisy)
                  if os.path.isfile(os.path.join(args.noisy, d, "index.csv")))
    thresholds = [6, 7, 8, 10, 12, 14]
    sweep = {(t, k): np.zeros(3, dtype=np.int64) for t in thresholds for k in (3, 5)}
    known = np.zeros(3, dtype=np.int64)
    hysteresis = np.zeros(3, dtype=np.int64)
    subject = near2 = near3 = 0
    var = args.sigma ** 2
    for cam in cams:
        with open(os.path.join(args.noisy, cam, "index.csv")) as f:
            files = [r["file"] for r in csv.DictReader(f)]
        empty = [load_yuv(os.path.join(args.clean, cam, n)) for n in files[:args.skip][-5:]]
        if not empty:
            raise SystemExit("%s: no empty frames before --skip" % cam)
        room = np.mean(empty, axis=0)
        for name in files[args.skip::args.step]:
            clean = load_yuv(os.path.join(args.clean, cam, name))
            noisy = load_yuv(os.path.join(args.noisy, cam, name))
            truth = cv2.imread(os.path.join(args.clean, "ground_truth", cam, name),
                               cv2.IMREAD_GRAYSCALE) > 0
            # The exact background of this frame: the noise-free frame where the subject is not
            # (shadows included), the room at this frame's gain behind the subject.
            gain = np.median(clean[:, :, 0][~truth] / np.maximum(room[:, :, 0][~truth], 1))
            behind = room.copy()
            behind[:, :, 0] *= gain
            background = np.where(truth[:, :, None], behind, clean)
            d = np.sqrt(((clean - behind) ** 2).sum(axis=2) / var)[truth]
            subject += truth.sum()
            near2 += (d < 2).sum()
            near3 += (d < 3).sum()
            chi2 = ((noisy - background) ** 2).sum(axis=2) / var
            for t in thresholds:
                est = (chi2 > t).astype(np.uint8) * 255
                for k in (3, 5):
                    m = cv2.medianBlur(est, k) > 0
                    sweep[(t, k)] += [(m & truth).sum(), (m & ~truth).sum(), (~m & truth).sum()]
            # Hysteresis: the 3x3 median of chi2 > 8, keeping the components that reach chi2 > 16
            # somewhere (what the fast mask's blob removal approximates by area).
            weak = (cv2.medianBlur((chi2 > 8).astype(np.uint8) * 255, 3) > 0).astype(np.uint8)
            n, labels = cv2.connectedComponents(weak, connectivity=8)
            keep = np.zeros(n, dtype=bool)
            keep[np.unique(labels[(chi2 > 16) & (weak > 0)])] = True
            keep[0] = False
            m = keep[labels]
            hysteresis += [(m & truth).sum(), (m & ~truth).sum(), (~m & truth).sum()]
            # Knowing the subject's colour: nearer to it than to the background (the background
            # pixels, whose subject colour is unknown, by the χ² test at the best threshold).
            to_subject = ((noisy - clean) ** 2).sum(axis=2) / var
            est = np.where(truth, to_subject < chi2, chi2 > 12).astype(np.uint8) * 255
            m = cv2.medianBlur(est, 3) > 0
            known += [(m & truth).sum(), (m & ~truth).sum(), (~m & truth).sum()]
    if subject == 0:
        raise SystemExit("no subject pixels after --skip")
    print("subject pixels within 2 sigma of the background behind them: %.1f %%, within 3 sigma: %.1f %%"
          % (100 * near2 / subject, 100 * near3 / subject))
    for t in thresholds:
        print("chi2 > %2d: F1 %.4f after a 3x3 median, %.4f after 5x5"
              % (t, f1(sweep[(t, 3)]), f1(sweep[(t, 5)])))
    best = max(sweep, key=lambda k: f1(sweep[k]))
    print("best uniform-p1 threshold with the exact background: F1 %.4f (chi2 > %d, %dx%d median)"
          % (f1(sweep[best]), best[0], best[1], best[1]))
    print("the same, hysteresis (median of chi2 > 8, components reaching chi2 > 16): F1 %.4f"
          % f1(hysteresis))
    print("knowing each subject pixel's exact colour: F1 %.4f (3x3 median)" % f1(known))


if __name__ == "__main__":
    main()
