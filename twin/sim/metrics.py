"""Tension-coordination metrics over the 1 kHz samples (SPEC Sec. 6).

``rms`` is a true root mean square; ``rss`` the root of the sum of squares, which is what the
paper's Table 2 "RMSE" column fits (values 10-25 times the maximum cannot be an RMS). Both are
reported so users can compare with the paper. ``max_ratio`` is max |dF| / F_avg over the
samples; the regulation check is max_ratio <= 10 % (SPEC's reading of the +/-10 % rule).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

REGULATION_LIMIT = 0.10


def tension_metrics(tension_n: np.ndarray) -> dict[str, float | bool]:
    """Metrics of a (n_samples, 2) tension record."""
    d_f = tension_n[:, 0] - tension_n[:, 1]
    f_avg = tension_n.mean(axis=1)
    ratio = np.abs(d_f) / np.abs(f_avg)
    max_ratio = float(ratio.max())
    return {
        "rms_n": float(np.sqrt(np.mean(d_f * d_f))),
        "rss_n": float(np.sqrt(np.sum(d_f * d_f))),
        "max_abs_n": float(np.abs(d_f).max()),
        "max_ratio": max_ratio,
        "within_regulation": bool(max_ratio <= REGULATION_LIMIT),
    }


def json_value(v: Any) -> Any:
    """JSON has no NaN or infinity: a value that did not come out (or is unbounded) is null."""
    return None if isinstance(v, float) and not math.isfinite(v) else v
