"""The one place OpenImageIO (``warpcam[io]``) is imported: an error that says how to install it."""

from __future__ import annotations


def import_oiio(purpose: str):
    """The ``OpenImageIO`` module; ModuleNotFoundError naming ``purpose`` and the extra when it is missing.

    Parameters
    ----------
    purpose : str
        What needs it, for the message (``"reading height maps"``).
    """
    try:
        import OpenImageIO
    except ImportError as exc:
        raise ModuleNotFoundError(f"{purpose} needs OpenImageIO: pip install 'warpcam[io]'") from exc
    return OpenImageIO


def have_oiio() -> bool:
    """Whether OpenImageIO imports (the NumPy-only readers and writers stand in where it does not)."""
    try:
        import_oiio("")
    except ModuleNotFoundError:
        return False
    return True
