"""Where the ``blender_binary`` tests find a Blender executable: ``WARPCAM_BLENDER``, else ``blender`` on PATH.

Without one those tests are skipped with the reason in pytest's summary, unless ``WARPCAM_REQUIRE_BLENDER``
is set (``.ci/run`` sets it after installing Debian's Blender): then a missing binary fails them.
"""

import os
import shutil

REQUIRE_VAR = "WARPCAM_REQUIRE_BLENDER"
BLENDER_VAR = "WARPCAM_BLENDER"


def find_blender() -> str | None:
    """Path of the Blender executable to test with, or None."""
    named = os.environ.get(BLENDER_VAR)
    if named:
        return shutil.which(named) or (named if os.access(named, os.X_OK) else None)
    return shutil.which("blender")


def blender() -> str:
    """:func:`find_blender`, for a test that already passed the marker check (conftest)."""
    exe = find_blender()
    assert exe is not None, "conftest lets blender_binary tests run only with a Blender executable"
    return exe


def blender_env(extra: dict | None = None) -> dict:
    """Environment for a Blender child process: Python's ``os.environ`` plus ``extra``.

    Passed explicitly because the bpy module sets variables in the C environment when it initialises colour
    management (``OCIO`` pointing at its own config), which a child started with ``env=None`` would inherit —
    and an older Blender binary cannot read a newer OCIO config.
    """
    env = {k: v for k, v in os.environ.items() if not (k == "OCIO" and "bpy" in v)}
    env.update(extra or {})
    return env
