"""finbench bench software: device URLs and transports, campaign, runner, live view and the CLI."""

from domain import __version__

__all__ = ["__version__"]
