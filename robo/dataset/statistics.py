"""Feature statistics in LeRobot's layout: min, max, mean, std, count, q01/q10/q50/q90/q99.

Numeric features: exact per episode; across episodes either combined count-weighted (the
writer's running aggregate, quantiles averaged as LeRobot does) or recomputed streaming with
bounded memory (`StreamingStats`: one pass for moments, one for fixed-bin histograms).
Images: per channel on pixels / 255, exact from 256-bin histograms, shape (3, 1, 1).
"""

from __future__ import annotations

import numpy as np

QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}
STAT_NAMES = ("min", "max", "mean", "std", "count", *QUANTILES)


def array_stats(x: np.ndarray) -> dict[str, np.ndarray]:
    """Exact stats over axis 0 of a (N, *shape) array."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    out = {"min": x.min(0), "max": x.max(0), "mean": x.mean(0), "std": x.std(0),
           "count": np.array([len(x)], dtype=np.int64)}
    qs = np.quantile(x, list(QUANTILES.values()), axis=0)
    for name, q in zip(QUANTILES, qs, strict=True):
        out[name] = q
    return out


def channel_histogram(images: np.ndarray) -> np.ndarray:
    """(C, 256) counts of the pixel values of uint8 (..., H, W, C) images."""
    c = images.shape[-1]
    flat = images.reshape(-1, c)
    return np.stack([np.bincount(flat[:, i], minlength=256) for i in range(c)]).astype(np.int64)


def _hist_quantile(cum: np.ndarray, centers: np.ndarray, q: float) -> float:
    """np.quantile(..., method='linear') of the values a histogram holds (values at `centers`)."""
    n = cum[-1]
    pos = q * (n - 1)
    lo, hi = int(np.floor(pos)), int(np.ceil(pos))
    v_lo = centers[np.searchsorted(cum, lo + 1)]
    v_hi = centers[np.searchsorted(cum, hi + 1)]
    return float(v_lo + (v_hi - v_lo) * (pos - lo))


def histogram_stats(hist: np.ndarray, centers: np.ndarray, frames: int) -> dict[str, np.ndarray]:
    """Per-channel image stats (shape (C,1,1)) from (C, 256) pixel histograms; count = frames."""
    out: dict[str, list] = {k: [] for k in STAT_NAMES if k != "count"}
    for h in hist:
        n = h.sum()
        nz = np.nonzero(h)[0]
        mean = float((h * centers).sum() / n)
        out["min"].append(centers[nz[0]])
        out["max"].append(centers[nz[-1]])
        out["mean"].append(mean)
        out["std"].append(float(np.sqrt(max((h * (centers - mean) ** 2).sum() / n, 0.0))))
        cum = np.cumsum(h)
        for name, q in QUANTILES.items():
            out[name].append(_hist_quantile(cum, centers, q))
    res = {k: np.asarray(v, dtype=np.float64).reshape(-1, 1, 1) for k, v in out.items()}
    res["count"] = np.array([frames], dtype=np.int64)
    return res


PIXEL_CENTERS = np.arange(256, dtype=np.float64) / 255.0


def image_stats(hist: np.ndarray, frames: int) -> dict[str, np.ndarray]:
    return histogram_stats(hist, PIXEL_CENTERS, frames)


def aggregate(stats: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Combine per-episode stats of one feature: exact min/max/mean/std, count-weighted quantiles."""
    stats = [s for s in stats if s and int(np.asarray(s["count"]).sum()) > 0]
    if not stats:
        return {}
    counts = np.array([float(np.asarray(s["count"]).sum()) for s in stats])
    total = counts.sum()
    shape = np.asarray(stats[0]["mean"]).shape
    w = (counts / total).reshape(-1, *([1] * len(shape)))
    means = np.stack([np.asarray(s["mean"], np.float64) for s in stats])
    stds = np.stack([np.asarray(s["std"], np.float64) for s in stats])
    mean = (w * means).sum(0)
    # Parallel variance: E[var] + Var[mean].
    var = (w * (stds**2 + (means - mean) ** 2)).sum(0)
    out = {
        "min": np.min(np.stack([np.asarray(s["min"], np.float64) for s in stats]), 0),
        "max": np.max(np.stack([np.asarray(s["max"], np.float64) for s in stats]), 0),
        "mean": mean, "std": np.sqrt(np.maximum(var, 0.0)),
        "count": np.array([int(total)], dtype=np.int64),
    }
    for name in QUANTILES:
        if all(name in s for s in stats):
            out[name] = (w * np.stack([np.asarray(s[name], np.float64) for s in stats])).sum(0)
    return out


class StreamingStats:
    """Exact moments and min/max, histogram quantiles: two passes, memory O(dims x bins)."""

    def __init__(self, bins: int = 4096):
        self.bins = bins
        self.n = 0
        self.mean: np.ndarray | None = None
        self.m2: np.ndarray | None = None
        self.min: np.ndarray | None = None
        self.max: np.ndarray | None = None
        self.hist: np.ndarray | None = None

    def update(self, x: np.ndarray) -> None:
        """Pass 1: add a (N, ...) chunk (Chan et al. merge of mean and M2)."""
        x = np.asarray(x, dtype=np.float64).reshape(len(x), -1)
        if not len(x):
            return
        n, mean, m2 = len(x), x.mean(0), x.var(0) * len(x)
        if self.mean is None:
            self.n, self.mean, self.m2, self.min, self.max = n, mean, m2, x.min(0), x.max(0)
            return
        tot = self.n + n
        delta = mean - self.mean
        self.mean = self.mean + delta * n / tot
        self.m2 = self.m2 + m2 + delta**2 * self.n * n / tot
        self.n = tot
        self.min = np.minimum(self.min, x.min(0))
        self.max = np.maximum(self.max, x.max(0))

    def update_hist(self, x: np.ndarray) -> None:
        """Pass 2: histogram a chunk between the min and max found in pass 1."""
        x = np.asarray(x, dtype=np.float64).reshape(len(x), -1)
        d = x.shape[1]
        if self.hist is None:
            self.hist = np.zeros((d, self.bins), dtype=np.int64)
        span = np.where(self.max > self.min, self.max - self.min, 1.0)
        idx = np.clip(((x - self.min) / span * self.bins).astype(np.int64), 0, self.bins - 1)
        flat = idx + np.arange(d) * self.bins
        self.hist += np.bincount(flat.ravel(), minlength=d * self.bins).reshape(d, self.bins)

    def result(self, shape: tuple[int, ...]) -> dict[str, np.ndarray]:
        out = {"min": self.min, "max": self.max, "mean": self.mean,
               "std": np.sqrt(np.maximum(self.m2 / max(self.n, 1), 0.0))}
        out = {k: v.reshape(shape) for k, v in out.items()}
        out["count"] = np.array([self.n], dtype=np.int64)
        for name, q in QUANTILES.items():
            vals = []
            for j, h in enumerate(self.hist):
                if self.max[j] <= self.min[j]:
                    vals.append(self.min[j])
                    continue
                # np.quantile's 'linear' definition on order statistics located in the histogram.
                cum = np.cumsum(h)
                pos = q * (self.n - 1)
                k = int(np.floor(pos))
                lo = self._order_stat(j, h, cum, k)
                hi = self._order_stat(j, h, cum, min(k + 1, self.n - 1))
                vals.append(lo + (pos - k) * (hi - lo))
            out[name] = np.asarray(vals).reshape(shape)
        return out

    def _order_stat(self, j: int, h: np.ndarray, cum: np.ndarray, k: int) -> float:
        """The k-th smallest value (0-based), to within a bin: exact at the ends."""
        if k <= 0:
            return float(self.min[j])
        if k >= self.n - 1:
            return float(self.max[j])
        b = int(np.searchsorted(cum, k + 1))
        before = cum[b - 1] if b else 0
        width = (self.max[j] - self.min[j]) / self.bins
        v = self.min[j] + (b + (k - before + 0.5) / max(h[b], 1)) * width
        return float(np.clip(v, self.min[j], self.max[j]))


def to_json(stats: dict[str, dict[str, np.ndarray]]) -> dict:
    return {k: {s: np.asarray(v).tolist() for s, v in st.items()} for k, st in stats.items()}


def from_json(obj: dict) -> dict[str, dict[str, np.ndarray]]:
    return {k: {s: np.asarray(v) for s, v in st.items()} for k, st in obj.items()}


def flatten_episode_stats(stats: dict[str, dict[str, np.ndarray]]) -> dict[str, list]:
    """{feature: {stat: arr}} -> {"stats/<feature>/<stat>": nested list} (episodes columns)."""
    return {f"stats/{k}/{s}": np.asarray(v).tolist() for k, st in stats.items() for s, v in st.items()}


def unflatten_episode_stats(row: dict) -> dict[str, dict[str, np.ndarray]]:
    out: dict[str, dict[str, np.ndarray]] = {}
    for col, v in row.items():
        if not col.startswith("stats/") or v is None:
            continue
        feature, _, stat = col[len("stats/"):].rpartition("/")
        out.setdefault(feature, {})[stat] = np.asarray(v)
    return out
