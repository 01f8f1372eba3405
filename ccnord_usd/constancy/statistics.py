"""Summary statistics of per-image errors, as reported in colour-constancy papers.

* mean, median;
* trimean = (Q1 + 2 Q2 + Q3) / 4 (Tukey), quartiles by linear interpolation
  (``numpy.quantile``'s default);
* best 25 % = mean of the errors <= P25;
* worst 25 % = mean of the errors >= P75 (C5's public evaluation code uses
  <= P75 there, which is a bug: that is the best 75 %).

NaN or Inf errors are rejected (``ValueError``): a benchmark must not hide them.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class Summary:
    """Statistics of one set of errors (same unit as the errors)."""

    n: int
    mean: float
    median: float
    trimean: float
    best25: float
    worst25: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def summarize(errors: np.ndarray) -> Summary:
    """Mean, median, trimean, best-25 % and worst-25 % means of a 1-D error array.

    Raises
    ------
    ValueError
        Empty input, or any NaN / Inf error.
    """
    e = np.asarray(errors, dtype=np.float64).ravel()
    if e.size == 0:
        raise ValueError("no errors to summarise")
    if not np.isfinite(e).all():
        raise ValueError(f"{int(np.count_nonzero(~np.isfinite(e)))} error value(s) are NaN or Inf")
    q1, q2, q3 = np.quantile(e, [0.25, 0.5, 0.75])
    return Summary(
        n=int(e.size),
        mean=float(e.mean()),
        median=float(q2),
        trimean=float((q1 + 2.0 * q2 + q3) / 4.0),
        best25=float(e[e <= q1].mean()),
        worst25=float(e[e >= q3].mean()),
    )
