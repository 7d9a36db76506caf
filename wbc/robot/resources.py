"""Find robot description files shipped by installed Python packages.

``example-robot-data`` on PyPI is a cmeel package: it installs its robots under
``<site-packages>/cmeel.prefix/share/example-robot-data/robots`` and no Python
module.  We find that folder through the installed distribution's metadata, so
no path of one machine is ever written down.
"""

from __future__ import annotations

import importlib.metadata as md
from functools import cache
from pathlib import Path

from wbc.errors import ConfigError

#: distribution name -> folder inside it that holds the robot descriptions
_PACKAGE_DATA = {
    "example-robot-data": "cmeel.prefix/share/example-robot-data",
}


@cache
def package_root(package: str) -> Path:
    """Return the data root of an installed package that ships robot files."""
    if package not in _PACKAGE_DATA:
        raise ConfigError(f"unknown robot data package; known: {sorted(_PACKAGE_DATA)}",
                          field="urdf.package", value=package)
    try:
        dist = md.distribution(package)
    except md.PackageNotFoundError:
        raise ConfigError(f"the package '{package}' is not installed (pip install {package})",
                          field="urdf.package", value=package) from None
    root = Path(dist.locate_file(_PACKAGE_DATA[package]))
    if not root.is_dir():
        raise ConfigError(f"'{package}' is installed but has no folder {_PACKAGE_DATA[package]}",
                          field="urdf.package", value=package)
    return root


def resolve_package_file(package: str, path: str) -> Path:
    """``path`` inside the data root of ``package`` (e.g. robots/baxter_description/urdf/...)."""
    f = package_root(package) / path
    if not f.is_file():
        raise ConfigError(f"no such file in package '{package}'", field="urdf.path", value=path)
    return f
