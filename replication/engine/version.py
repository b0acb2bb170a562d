"""The installed package's version (written into every log's provenance)."""
from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("replication")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"
