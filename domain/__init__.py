"""The fin's shared vocabulary (above `protocol`, below `bench` and `analysis`): gait, Eq. 1, tables, materials,
channels and the recording format. Imports run protocol <- domain <- bench <- analysis, never back up."""

from importlib.metadata import PackageNotFoundError, version

try:  # pyproject.toml is the one source of the version
    __version__ = version("finbench")
except PackageNotFoundError:  # pragma: no cover - running from a tree that was never installed
    __version__ = "0+unknown"
