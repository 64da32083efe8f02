"""The command line and the viser review UI: thin wiring from user actions to the domain."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("tiptrack")  # pyproject.toml holds the one version
except PackageNotFoundError:  # a checkout on the path that was never installed
    __version__ = "0+unknown"
