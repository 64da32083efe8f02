"""The command line and the viser review UI: thin wiring from user actions to the domain."""

__version__ = "0.1.0"
