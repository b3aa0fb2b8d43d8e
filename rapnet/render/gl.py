"""Headless OpenGL for MuJoCo: pick a backend that works, or say what to install.

MuJoCo chooses its OpenGL backend from ``MUJOCO_GL`` when ``mujoco`` is first imported,
and PyOpenGL fixes its platform (``PYOPENGL_PLATFORM``) on its first import, so a process
cannot switch backends once one is loaded. :func:`select_backend` therefore probes each
candidate in a short subprocess (only when ``MUJOCO_GL`` is unset) and then sets both
variables for this process and the workers it spawns. :func:`import_mujoco` is the one
place rapnet.render imports mujoco.
"""

from __future__ import annotations

import os
import subprocess
import sys

from rapnet.errors import RenderError

__all__ = ["BACKENDS", "DEBIAN_PACKAGES", "select_backend", "import_mujoco", "probe_backend", "make_gl_context"]

#: Backends tried in order: Mesa's EGL (software llvmpipe without a GPU), then OSMesa.
BACKENDS = ("egl", "osmesa")

#: Debian packages each backend needs (what .ci/run installs).
DEBIAN_PACKAGES = {
    "egl": ("libegl1", "libgl1", "libegl-mesa0", "libgl1-mesa-dri"),
    "osmesa": ("libosmesa6", "libgl1-mesa-dri"),
}

_PROBE = (
    "import mujoco\n"
    "c = mujoco.GLContext(16, 16)\n"
    "c.make_current()\n"
    "c.free()\n"
)


def _install_hint() -> str:
    pk = sorted({p for v in DEBIAN_PACKAGES.values() for p in v})
    return f"install the Debian packages {' '.join(pk)} (apt-get install -y ...) or set MUJOCO_GL to a working backend"


def probe_backend(name: str, timeout_s: float = 60.0) -> tuple[bool, str]:
    """Try to make a 16x16 OpenGL context with backend ``name`` in a subprocess.

    Returns:
        (ok, message): message holds the last line of the error when it failed.
    """
    env = dict(os.environ, MUJOCO_GL=name, PYOPENGL_PLATFORM=name)
    try:
        res = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True,
                             text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return False, f"timed out after {timeout_s:.0f} s"
    if res.returncode == 0:
        return True, "ok"
    lines = [ln for ln in (res.stderr or res.stdout).strip().splitlines() if ln.strip()]
    return False, lines[-1] if lines else f"exit code {res.returncode}"


def select_backend(candidates: tuple[str, ...] = BACKENDS) -> str:
    """The OpenGL backend for MuJoCo, set in ``MUJOCO_GL`` (and ``PYOPENGL_PLATFORM``).

    An existing ``MUJOCO_GL`` is respected and not probed. Otherwise each candidate is
    probed in a subprocess and the first that works is chosen.

    Raises:
        RenderError: no candidate could make a context; the message names each backend
            tried, its error, and the Debian packages to install.
    """
    chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
    if chosen:
        os.environ.setdefault("PYOPENGL_PLATFORM", chosen if chosen in ("egl", "osmesa") else "")
        if not os.environ["PYOPENGL_PLATFORM"]:
            del os.environ["PYOPENGL_PLATFORM"]
        return chosen
    if "mujoco" in sys.modules:
        raise RenderError(
            "mujoco was imported before an OpenGL backend was chosen and MUJOCO_GL is unset; "
            "set MUJOCO_GL=egl (or osmesa) before the first `import mujoco`"
        )
    errors = []
    for name in candidates:
        ok, msg = probe_backend(name)
        if ok:
            os.environ["MUJOCO_GL"] = name
            os.environ["PYOPENGL_PLATFORM"] = name
            return name
        errors.append(f"{name}: {msg}")
    raise RenderError(
        f"no OpenGL context could be made for MuJoCo; tried {', '.join(errors)}; {_install_hint()}"
    )


def import_mujoco():
    """Import mujoco after choosing the backend (see :func:`select_backend`)."""
    if "mujoco" not in sys.modules:
        select_backend()
    try:
        import mujoco
    except (ImportError, RuntimeError, OSError) as exc:  # e.g. an invalid MUJOCO_GL value
        raise RenderError(
            f"mujoco could not be imported with MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r} ({exc}); "
            f"backends rapnet tries: {', '.join(BACKENDS)}; {_install_hint()}"
        ) from exc
    return mujoco


def make_gl_context(width: int, height: int):
    """A current MuJoCo GLContext of ``width`` x ``height`` pixels.

    Raises:
        RenderError: the context could not be made; names the backend and what to install.
    """
    mujoco = import_mujoco()
    backend = os.environ.get("MUJOCO_GL", "")
    try:
        ctx = mujoco.GLContext(int(width), int(height))
        ctx.make_current()
    except Exception as exc:  # the backends raise ImportError, RuntimeError, OSError, GL errors
        raise RenderError(
            f"no OpenGL context with MUJOCO_GL={backend!r} ({type(exc).__name__}: {exc}); "
            f"backends rapnet tries: {', '.join(BACKENDS)}; {_install_hint()}"
        ) from exc
    return ctx
