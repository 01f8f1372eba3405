"""Check, without VTK, that headless OpenGL through EGL can work in this process.

VTK 9.7 does not fail cleanly without an EGL driver: it falls back to OSMesa and,
when that is missing too, crashes the interpreter.  So the backend probes EGL
first with ctypes, the way VTK's ``vtkEGLRenderWindow`` opens it (the
``EGL_EXT_platform_device`` path): load ``libEGL.so.1``, list EGL devices,
initialise one.  Any failure becomes a one-line message naming the Debian
packages that provide headless EGL on Mesa's llvmpipe.
"""

from __future__ import annotations

import ctypes

#: Debian packages that provide headless EGL with Mesa's software rasteriser.
EGL_DEBIAN_PACKAGES: tuple[str, ...] = ("libegl1", "libegl-mesa0", "libgl1-mesa-dri")

_EGL_PLATFORM_DEVICE_EXT = 0x313F


def install_hint() -> str:
    """The install command for the headless EGL driver packages."""
    return f"install them with: apt-get install {' '.join(EGL_DEBIAN_PACKAGES)}"


def probe_egl() -> str | None:
    """Try to initialise an EGL device.

    Returns
    -------
    str or None
        None when an EGL device initialises; otherwise a short description of
        what failed (no library, no vendor/device, no driver).
    """
    try:
        egl = ctypes.CDLL("libEGL.so.1")
    except OSError:
        return "libEGL.so.1 not found"
    egl.eglGetProcAddress.restype = ctypes.c_void_p
    egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
    query_ptr = egl.eglGetProcAddress(b"eglQueryDevicesEXT")
    display_ptr = egl.eglGetProcAddress(b"eglGetPlatformDisplayEXT")
    if not query_ptr or not display_ptr:
        return "EGL has no device extension (no EGL vendor library)"
    query_devices = ctypes.CFUNCTYPE(ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_void_p),
                                     ctypes.POINTER(ctypes.c_int))(query_ptr)
    get_display = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_uint, ctypes.c_void_p, ctypes.c_void_p)(display_ptr)
    devices = (ctypes.c_void_p * 16)()
    count = ctypes.c_int(0)
    if not query_devices(16, devices, ctypes.byref(count)) or count.value <= 0:
        return "no EGL device found (no EGL vendor library, e.g. Mesa's, is installed)"
    egl.eglInitialize.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_int)]
    egl.eglInitialize.restype = ctypes.c_uint
    egl.eglTerminate.argtypes = [ctypes.c_void_p]
    for i in range(count.value):
        display = get_display(_EGL_PLATFORM_DEVICE_EXT, devices[i], None)
        if not display:
            continue
        major, minor = ctypes.c_int(0), ctypes.c_int(0)
        if egl.eglInitialize(display, ctypes.byref(major), ctypes.byref(minor)):
            egl.eglTerminate(display)
            return None
    return "no EGL device initialises (the Mesa DRI/llvmpipe driver is missing)"
