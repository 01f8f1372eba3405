"""The render pipeline on top of any backend: jobs, noise, relighting, executors, dataset runs.

Modules: :mod:`~ccnord_usd.render.jobs` (variant selections, per-scene jobs, reading colours and
noise from stages), :mod:`~ccnord_usd.render.noise`, :mod:`~ccnord_usd.render.relight`,
:mod:`~ccnord_usd.render.executor` (serial and process-pool executors; one backend per worker
process) and :mod:`~ccnord_usd.render.pipeline` (``ccnord render`` / ``render-stage``).
See ``docs/rendering.md``.
"""
