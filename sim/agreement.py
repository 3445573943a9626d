"""Whether two renders of one scene agree: the same scene path traced by two Mitsuba variants
(``cuda_ad_mono`` on a GPU against ``llvm_ad_mono`` on the CPU, say) cannot agree pixel for
pixel (their random numbers differ), only in distribution. :func:`image_agreement` says how
far apart they are on the pixels that matter (directly lit part and bin surfaces), next to
what Monte Carlo noise alone would give.
"""

import numpy as np

from scenes.errors import InputError


def image_agreement(a, b, mask, *, noise):
    """``dict``: how far linear radiance images ``a`` and ``b`` ((H, W), the same scene and
    light) are apart over ``mask`` ((H, W) bool; the lit pixels).

    - ``mean_ratio``: mean of ``b`` over mean of ``a`` (a bias shows here: 1 when they agree);
    - ``median_relative_difference``: median of ``|b - a| / ((a + b) / 2)``;
    - ``expected``: that median for two independent renders each with relative noise
      ``noise`` (a pixel's standard deviation over its mean): ``|N(0, 2 noise^2)|``'s median,
      ``0.6745 * sqrt(2) * noise``;
    - ``agree``: the bias under 1% and the median difference under twice ``expected``.
    """
    a, b, mask = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64), np.asarray(mask, dtype=bool)
    if a.shape != b.shape or a.shape != mask.shape or a.ndim != 2:
        raise InputError(f"images {a.shape} and {b.shape}, mask {mask.shape}: expected two (H, W) images of one "
                         "scene and light, and their (H, W) mask")
    use = mask & (a > 0) & (b > 0)
    if use.sum() < 100:
        raise InputError(f"mask: {int(use.sum())} lit pixels with radiance in both images; expected at least 100")
    x, y = a[use], b[use]
    ratio = float(y.mean() / x.mean())
    median = float(np.median(np.abs(y - x) / ((x + y) / 2)))
    expected = 0.6745 * np.sqrt(2.0) * float(noise)
    return {"pixels": int(use.sum()), "mean_ratio": ratio, "median_relative_difference": median,
            "expected": expected, "agree": bool(abs(ratio - 1) < 0.01 and median < 2 * expected)}
