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


def tension_metrics(tension_n: np.ndarray, min_segment_n: np.ndarray | None = None,
                    static_n: np.ndarray | None = None,
                    period_s: float = 1e-3) -> dict[str, float | bool]:
    """Metrics of a (n_samples, 2) tension record; with the per-sample smallest rope-element
    force ``min_segment_n`` (n,) and the static tensions, the rope-safety metrics too:
    ``min_rope_tension_n`` (over every segment, link and sample), ``slack_s`` (time during
    which some element is slack: samples with a zero force times the period),
    ``peak_tension_n`` (the largest load-cell tension) and ``snatch_factor`` (that peak over
    the larger static load-cell tension ``static_n``; ``Rollout.metrics`` passes the static
    tension of the heaviest conveyance of the run, payload included)."""
    d_f = tension_n[:, 0] - tension_n[:, 1]
    f_avg = tension_n.mean(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):   # both ropes slack: F_avg = 0
        ratio = np.abs(d_f) / np.abs(f_avg)
    ratio = np.where(np.isnan(ratio), math.inf, ratio)
    max_ratio = float(ratio.max())
    out: dict[str, float | bool] = {
        "rms_n": float(np.sqrt(np.mean(d_f * d_f))),
        "rss_n": float(np.sqrt(np.sum(d_f * d_f))),
        "max_abs_n": float(np.abs(d_f).max()),
        "max_ratio": max_ratio,
        "within_regulation": bool(max_ratio <= REGULATION_LIMIT),
    }
    if min_segment_n is not None and len(min_segment_n):
        peak = float(tension_n.max())
        out["min_rope_tension_n"] = float(min_segment_n.min())
        out["slack_s"] = float(np.count_nonzero(min_segment_n <= 0.0) * period_s)
        out["peak_tension_n"] = peak
        if static_n is not None and float(np.max(static_n)) > 0:
            out["snatch_factor"] = peak / float(np.max(static_n))
    return out


def json_value(v: Any) -> Any:
    """JSON has no NaN or infinity: a value that did not come out (or is unbounded) is null."""
    return None if isinstance(v, float) and not math.isfinite(v) else v
