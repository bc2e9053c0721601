"""scikit-image's shape index on a raw float32 height grid, for drape's comparison test.

usage: skimage_shape_index.py IN.f32 WIDTH HEIGHT SIGMA OUT.f32 [SMOOTHED.f32]

IN.f32 holds WIDTH*HEIGHT little-endian float32 heights, row-major, row 0 first; OUT.f32
receives skimage.feature.shape_index(heights, sigma, mode="nearest") the same way, and
SMOOTHED.f32 (optional) the heights smoothed by the same Gaussian
(scipy.ndimage.gaussian_filter, which scikit-image's Hessian differentiates).
"""

import sys

import numpy as np
from skimage.feature import shape_index


def main() -> int:
    if len(sys.argv) not in (6, 7):
        print(__doc__, file=sys.stderr)
        return 2
    src, w, h, sigma, dst = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4]), sys.argv[5]
    z = np.fromfile(src, dtype="<f4")
    if z.size != w * h:
        print(f"{src}: {z.size} values, expected {w} x {h}", file=sys.stderr)
        return 1
    z = z.reshape(h, w).astype(np.float64)
    s = shape_index(z, sigma=sigma, mode="nearest")
    s.astype("<f4").tofile(dst)
    if len(sys.argv) == 7:
        from scipy.ndimage import gaussian_filter

        gaussian_filter(z, sigma, mode="nearest").astype("<f4").tofile(sys.argv[6])
    return 0


if __name__ == "__main__":
    sys.exit(main())
