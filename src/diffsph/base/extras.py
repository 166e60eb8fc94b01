"""Optional extras: features whose packages are not installed by ``pip install diffsph``.

:data:`EXTRAS` maps an extra of ``pyproject.toml`` to the modules it provides; :func:`require` raises
one :class:`~diffsph.base.errors.MissingExtraError` naming the pip command when one is missing (the CLI
prints it as one line, exit 2), and :func:`available` asks without raising (tests skip on it).
"""
from __future__ import annotations

import importlib
import importlib.util

from .errors import MissingExtraError

__all__ = ["EXTRAS", "available", "require", "import_from_extra"]

#: extra -> the importable modules it installs (keep in step with [project.optional-dependencies])
EXTRAS = {
    "optx": ("optimistix", "equinox"),
    "camera": ("tifffile", "imagecodecs", "imageio", "imageio_ffmpeg", "pyMRAW"),
}


def _missing(extra: str) -> list[str]:
    return [m for m in EXTRAS[extra] if importlib.util.find_spec(m) is None]


def available(extra: str) -> bool:
    """Whether every module of ``extra`` can be imported."""
    return not _missing(extra)


def require(extra: str, feature: str) -> None:
    """Raise :class:`MissingExtraError` if ``extra`` is not installed; ``feature`` names what needs it."""
    missing = _missing(extra)
    if missing:
        raise MissingExtraError(f"{feature} needs the optional package{'s' if len(missing) > 1 else ''} "
                                f"{' and '.join(missing)}: pip install \"diffsph[{extra}]\"")


def import_from_extra(module: str, extra: str, feature: str):
    """Import ``module`` (one that ``extra`` installs) or raise :class:`MissingExtraError` naming the pip
    command; ``feature`` says what needs it (e.g. "reading TIFF files")."""
    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise MissingExtraError(f"{feature} needs the optional package {module.split('.')[0]!r} "
                                f"({type(e).__name__}: {e}): pip install \"diffsph[{extra}]\"") from None
