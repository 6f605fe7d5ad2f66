#!/usr/bin/env python3
"""OpenCV MOG2 on the frames of a `rigtrack record` recording, for comparison with rigtrack's
background model: per-frame time (one thread) and F1 against the recording's exact masks.

    rigtrack record --out /tmp/rec --frames 150          # 30 empty frames, then the subject
    python3 benches/mog2_compare.py /tmp/rec --skip 30    # pip install opencv-python-headless

MOG2 learns online from every frame (the empty ones first); F1 counts frames from --skip on.
Shadow pixels (MOG2's 127) count as background, as they do in rigtrack.
"""
import argparse
import csv
import os
import time

import cv2
import numpy as np


def load_frame(path):
    img = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    if img is None:
        raise SystemExit("cannot read %s" % path)
    if img.ndim == 3 and img.shape[2] == 2:
        return cv2.cvtColor(img, cv2.COLOR_YUV2BGR_YUYV)  # YUYV stored as grey+alpha pairs
    if img.ndim == 3 and img.shape[2] == 4:
        # Some OpenCV builds read grey+alpha PNGs as 4 channels: take grey and alpha back.
        pairs = np.dstack([img[:, :, 0], img[:, :, 3]])
        return cv2.cvtColor(pairs, cv2.COLOR_YUV2BGR_YUYV)
    return img


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("recording")
    ap.add_argument("--skip", type=int, default=30, help="frames of the empty scene")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    cams = sorted(d for d in os.listdir(args.recording)
                  if os.path.isfile(os.path.join(args.recording, d, "index.csv")))
    total = np.zeros(3, dtype=np.int64)
    times = []
    for cam in cams:
        mog = cv2.createBackgroundSubtractorMOG2(history=500, varThreshold=16, detectShadows=True)
        counts = np.zeros(3, dtype=np.int64)
        cam_times = []
        with open(os.path.join(args.recording, cam, "index.csv")) as f:
            rows = list(csv.DictReader(f))
        for row in rows:
            frame = load_frame(os.path.join(args.recording, cam, row["file"]))
            t0 = time.perf_counter()
            fg = mog.apply(frame)
            cam_times.append(time.perf_counter() - t0)
            if int(row["sequence"]) < args.skip:
                continue
            gt = cv2.imread(os.path.join(args.recording, "ground_truth", cam, row["file"]), cv2.IMREAD_GRAYSCALE)
            est, truth = fg == 255, gt > 0
            counts += [np.sum(est & truth), np.sum(est & ~truth), np.sum(~est & truth)]
        tp, fp, fn = counts
        f1 = 2 * tp / max(2 * tp + fp + fn, 1)
        print("%s: MOG2 %.2f ms/frame (median, one thread), F1 %.4f (precision %.4f, recall %.4f)"
              % (cam, 1000 * np.median(cam_times), f1, tp / max(tp + fp, 1), tp / max(tp + fn, 1)))
        total += counts
        times += cam_times
    tp, fp, fn = total
    print("all cameras: MOG2 %.2f ms/frame, F1 %.4f" % (1000 * np.median(times), 2 * tp / max(2 * tp + fp + fn, 1)))


if __name__ == "__main__":
    main()
