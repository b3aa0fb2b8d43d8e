"""OpenGL backend choice: a working backend is found; failures name what was tried."""

import os
import subprocess
import sys

import pytest

from rapnet.render.gl import DEBIAN_PACKAGES, probe_backend


def _run(code, **env):
    e = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    e.update(env)
    return subprocess.run([sys.executable, "-c", code], env=e, capture_output=True, text=True, timeout=120)


def test_egl_backend_works_headless():
    ok, msg = probe_backend("egl")
    assert ok, msg


def test_no_backend_names_the_tried_ones_and_packages():
    res = _run(
        "from rapnet.render.gl import select_backend\n"
        "from rapnet.errors import RenderError\n"
        "try:\n    select_backend(('nosuchgl', 'alsonot'))\n"
        "except RenderError as e:\n    print('ERR', e)\n"
    )
    assert "ERR" in res.stdout, res.stderr
    assert "nosuchgl" in res.stdout and "alsonot" in res.stdout
    assert all(p in res.stdout for p in DEBIAN_PACKAGES["egl"])


def test_unset_mujoco_gl_is_chosen_by_probing():
    res = _run("from rapnet.render.gl import select_backend\nprint(select_backend())")
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() in ("egl", "osmesa")


@pytest.mark.parametrize("value", ["bogus"])
def test_invalid_mujoco_gl_raises_render_error(value):
    res = _run(
        "from rapnet.render.renderer import StereoRenderer\n"
        "from rapnet.errors import RenderError\n"
        "try:\n    StereoRenderer(32, 24)\n"
        "except RenderError as e:\n    print('ERR', e)\n", MUJOCO_GL=value)
    assert "ERR" in res.stdout, res.stderr
    assert "MUJOCO_GL='bogus'" in res.stdout and "libegl1" in res.stdout
