"""Sub-commands of the CLI that run studies (simulate, montecarlo, ...)."""

from __future__ import annotations

from typing import Any


def register(sub: Any) -> None:
    """Add the study sub-commands to the CLI's sub-parser collection."""
    from . import cli_reproduce, cli_simulate, cli_study

    cli_simulate.register(sub)
    cli_study.register(sub)
    cli_reproduce.register(sub)
