"""quickster-hil: shared library, CLI and tooling around the robot processes."""

__version__ = "0.1.0"
