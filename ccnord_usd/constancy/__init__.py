"""Colour-constancy methods, metrics and the benchmark over rendered datasets.

Sub-modules
-----------
``methods``
    Illuminant estimators, one module per idea (Gray World ... BB-CC).  Each is a
    pure function ``estimate(image, mask=None, **parameters) -> (3,) float64`` that
    returns a unit-length, non-negative RGB illuminant estimate.
``learning``
    scikit-learn baselines on log-chroma histograms (trained on cluster lights).
``registry``
    Method names, Table I labels and run times, and the ``ccnord_usd.estimators``
    plug-in hook (entry points and ``module:function`` strings).
``metrics``, ``ciede2000``, ``statistics``
    Recovery / reproduction angular error, vectorised CIEDE2000, summary statistics.
``benchmark``
    Runs methods over ``DIR/renders/<backend>/`` and writes ``DIR/reports/``.
"""
