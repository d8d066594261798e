"""Where a description's model file and its ``package://`` roots are on this machine.

A package root is a folder given absolute, relative to the description file, or
relative to the install location of a pip-installed distribution (looked up with
:mod:`importlib.metadata`; nothing is downloaded). ``model.file`` is absolute,
relative to the description file, or ``package://NAME/path``.
"""
from __future__ import annotations

import importlib.metadata as metadata
from pathlib import Path

from drake_dcm.errors import ConfigError

PACKAGE_SCHEME = "package://"


def package_roots(description, description_file: Path, where: str) -> dict[str, Path]:
    """``{name: folder}`` of the description's ``model.packages``; ConfigError naming the
    package whose folder cannot be found."""
    roots = {}
    for i, p in enumerate(description.model.packages):
        field = f"{where}: model.packages[{i}]"
        if p.distribution:
            try:
                dist = metadata.distribution(p.distribution)
            except metadata.PackageNotFoundError:
                raise ConfigError(f"{field}.distribution: {p.distribution!r} is not installed "
                                  f"(pip install {p.distribution})") from None
            folder = Path(str(dist.locate_file(p.path)))
        else:
            folder = Path(p.path)
            if not folder.is_absolute():
                folder = description_file.parent / folder
        if not folder.is_dir():
            raise ConfigError(f"{field}.path: no such folder {folder}")
        roots[p.name] = folder.resolve()
    return roots


def resolve_uri(uri: str, roots: dict[str, Path], base: Path) -> Path:
    """The file a model refers to: ``package://NAME/rest`` in ``roots``, an absolute path,
    or a path relative to ``base``. KeyError if the package is not in ``roots``."""
    if uri.startswith(PACKAGE_SCHEME):
        name, _, rest = uri[len(PACKAGE_SCHEME):].partition("/")
        return roots[name] / rest
    if uri.startswith("file://"):
        uri = uri[len("file://"):]
    p = Path(uri)
    return p if p.is_absolute() else base / p


def model_path(description, description_file: Path, where: str) -> tuple[Path, dict]:
    """(absolute model file, package roots) of a description; ConfigError naming
    ``model.file`` or the package when one is missing."""
    roots = package_roots(description, description_file, where)
    uri = description.model.file
    try:
        path = resolve_uri(uri, roots, description_file.parent)
    except KeyError:
        name = uri[len(PACKAGE_SCHEME):].partition("/")[0]
        raise ConfigError(f"{where}: model.file: {uri}: no package {name!r} in "
                          f"model.packages") from None
    if not path.is_file():
        raise ConfigError(f"{where}: model.file: no such file {path}")
    return path.resolve(), roots
