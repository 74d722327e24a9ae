"""AutoOp: the command model that imitates an expert robot operator (data, training, runtime, evaluation, CLI)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__: str = version("autoop")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0+source"
