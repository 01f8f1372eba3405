"""The Mitsuba 3 backend (CPU, scalar variants): ``mitsuba`` (scalar_rgb) and ``mitsuba-spectral`` (scalar_spectral)."""

from render_backends.mitsuba_backend.backend import MitsubaBackend, MitsubaSpectralBackend

__all__ = ["MitsubaBackend", "MitsubaSpectralBackend"]
