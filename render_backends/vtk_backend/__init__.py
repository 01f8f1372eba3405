"""VTK render backend (headless OpenGL through EGL): see docs/vtk_backend.md.

Importing this package does not import VTK; the backend picks VTK's EGL window
(``VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow``) when no display is set,
before VTK is first imported.
"""

from render_backends.vtk_backend.backend import VTKBackend, box_filter

__all__ = ["VTKBackend", "box_filter"]
