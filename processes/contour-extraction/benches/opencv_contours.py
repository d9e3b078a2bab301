"""OpenCV's side of `cargo bench -p contour-extraction`, timed in the same run.

Reads the 8-bit PGM frame the bench wrote and times, on one thread, the work the extractor
does: Otsu threshold (cv2.threshold with THRESH_OTSU), findContours with the hierarchy
(RETR_CCOMP, CHAIN_APPROX_NONE), and the selection with moments (the largest outer contour by
cv2.contourArea, then cv2.moments of it). Only the cv2 calls are inside the clock
(time.perf_counter_ns); the frame is loaded once before.

Usage: python3 opencv_contours.py FRAME.pgm BUDGET_MS MAX_ITERS
Prints "threshold contours" on the first line, then one sample in ms per line.
"""

import sys
import time

import cv2


def extract(img):
    t, binary = cv2.threshold(img, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    contours, hierarchy = cv2.findContours(binary, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    best, best_area = None, -1.0
    if hierarchy is not None:
        for c, h in zip(contours, hierarchy[0]):
            if h[3] == -1:  # top level of RETR_CCOMP: an outer border
                area = cv2.contourArea(c)
                if area > best_area:
                    best, best_area = c, area
    m = cv2.moments(best) if best is not None else None
    return t, contours, m


def main():
    path, budget_ms, max_iters = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
    cv2.setNumThreads(1)
    img = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    if img is None:
        sys.exit(f"cannot read {path}")
    t, contours, _ = extract(img)  # warm-up
    samples = []
    start = time.perf_counter_ns()
    while len(samples) < max_iters and (
        time.perf_counter_ns() - start < budget_ms * 1e6 or len(samples) < 10
    ):
        t0 = time.perf_counter_ns()
        extract(img)
        samples.append((time.perf_counter_ns() - t0) / 1e6)
    print(f"{int(t)} {len(contours)}")
    print("\n".join(f"{s:.6f}" for s in samples))


if __name__ == "__main__":
    main()
