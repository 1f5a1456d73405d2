"""finbench bench software: device URLs and transports, campaign, runner, recorder, live view and the CLI."""

__version__ = "0.1.0"
