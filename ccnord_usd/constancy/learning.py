"""Learning-based baselines: scikit-learn regressors on log-chroma histograms.

The paper's C5 and C3AE need weights trained on real camera datasets, which
the project cannot ship.  These baselines measure the same effect on our data:
they are trained on images rendered under the 18 *cluster* illuminants only
(the "standard" lights) and tested on all 25 variants, so their error on the
7 off-CTC lights shows what a method that never saw such lights does.

Feature (:func:`log_chroma_histogram`): the 2-D histogram of
u = log(G/R), v = log(G/B) over the pixels whose channels are all above
``CHANNEL_FLOOR`` times the image maximum (dark pixels have no reliable
chroma) and below the saturation level 1.0, weighted by pixel brightness
R + G + B, normalised to sum 1, square-rooted (Hellinger embedding).  ``bins``
x ``bins`` bins over [-``uv_range``, ``uv_range``]^2; pixels outside fall in the
edge bins.  An image without usable pixels gives the all-zero feature.

Target: the illuminant's (log(G/R), log(G/B)), channels floored at 1e-3 of the
largest (a light with a zero channel is clipped there); predictions go back to
RGB as (exp(-u), 1, exp(-v)).

Models (deterministic: fixed ``random_state``, one thread):
``ridge`` (``Ridge(alpha=1e-2)``) and ``trees``
(``ExtraTreesRegressor(n_estimators=100, min_samples_leaf=2, random_state=0)``).
"""

from __future__ import annotations

import numpy as np

from ccnord_usd.constancy._image import as_linear_image, finish

CHANNEL_FLOOR = 1e-4
TARGET_FLOOR = 1e-3


def log_chroma_histogram(image: np.ndarray, *, bins: int = 32, uv_range: float = 3.0) -> np.ndarray:
    """The (bins*bins,) Hellinger-normalised log-chroma histogram of a linear image."""
    img = as_linear_image(image, planes=True)
    r, g, b = img[0].ravel(), img[1].ravel(), img[2].ravel()
    top = float(img.max())
    if not top > 0.0:
        return np.zeros(bins * bins)
    floor = CHANNEL_FLOOR * top
    ok = (r > floor) & (g > floor) & (b > floor) & (r < 1.0) & (g < 1.0) & (b < 1.0)
    if not ok.any():
        ok = (r > floor) & (g > floor) & (b > floor)
    if not ok.any():
        return np.zeros(bins * bins)
    r, g, b = r[ok], g[ok], b[ok]
    lg = np.log(g)
    u = np.clip(lg - np.log(r), -uv_range, uv_range)
    v = np.clip(lg - np.log(b), -uv_range, uv_range)
    h, _, _ = np.histogram2d(u, v, bins=bins, range=[[-uv_range, uv_range], [-uv_range, uv_range]], weights=r + g + b)
    s = h.sum()
    if not s > 0:
        return np.zeros(bins * bins)
    return np.sqrt(h.ravel() / s)


def illuminant_to_uv(rgb: np.ndarray) -> np.ndarray:
    """(n, 3) illuminants -> (n, 2) (log(G/R), log(G/B)), channels floored at TARGET_FLOOR of the max."""
    e = np.atleast_2d(np.asarray(rgb, dtype=np.float64))
    e = e / e.max(axis=1, keepdims=True)
    e = np.maximum(e, TARGET_FLOOR)
    return np.column_stack([np.log(e[:, 1] / e[:, 0]), np.log(e[:, 1] / e[:, 2])])


def uv_to_illuminant(uv: np.ndarray) -> np.ndarray:
    """(n, 2) log-chroma -> (n, 3) unit-norm RGB illuminants."""
    uv = np.atleast_2d(np.asarray(uv, dtype=np.float64))
    uv = np.clip(uv, -50.0, 50.0)
    rgb = np.column_stack([np.exp(-uv[:, 0]), np.ones(len(uv)), np.exp(-uv[:, 1])])
    return np.array([finish(x) for x in rgb])


class HistogramRegressor:
    """Regress the illuminant's log-chroma from an image's log-chroma histogram.

    Parameters
    ----------
    model
        ``ridge`` or ``trees``.
    bins, uv_range
        Histogram layout (see :func:`log_chroma_histogram`).
    """

    def __init__(self, model: str = "ridge", *, bins: int = 32, uv_range: float = 3.0) -> None:
        if model not in ("ridge", "trees"):
            raise ValueError(f"unknown model {model!r} (ridge, trees)")
        self.model_name = model
        self.bins = int(bins)
        self.uv_range = float(uv_range)
        self._model = None

    def features(self, image: np.ndarray) -> np.ndarray:
        return log_chroma_histogram(image, bins=self.bins, uv_range=self.uv_range)

    def _new_model(self):
        if self.model_name == "ridge":
            from sklearn.linear_model import Ridge

            return Ridge(alpha=1e-2)
        from sklearn.ensemble import ExtraTreesRegressor

        return ExtraTreesRegressor(n_estimators=100, min_samples_leaf=2, random_state=0, n_jobs=1)

    def fit(self, features: np.ndarray, illuminants: np.ndarray) -> HistogramRegressor:
        """Train on (n, bins*bins) features and (n, 3) illuminants (n >= 1)."""
        x = np.asarray(features, dtype=np.float64)
        y = illuminant_to_uv(illuminants)
        if len(x) == 0 or len(x) != len(y):
            raise ValueError(f"need matching, non-empty features and illuminants, got {len(x)} and {len(y)}")
        self._model = self._new_model()
        self._model.fit(x, y)
        return self

    def predict(self, features: np.ndarray) -> np.ndarray:
        """(n, 3) unit-norm RGB estimates."""
        if self._model is None:
            raise RuntimeError("HistogramRegressor.predict before fit")
        x = np.atleast_2d(np.asarray(features, dtype=np.float64))
        return uv_to_illuminant(self._model.predict(x))
