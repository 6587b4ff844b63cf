"""Shared CLI helpers: turning library errors into messages and exit codes."""

from __future__ import annotations

import sys

import click

from ..errors import NgnrmmError


def echo_warnings(warnings):
    """Print each warning of a command to stderr."""
    for w in warnings:
        click.echo(f"warning: {w}", err=True)


def note_computed_speeds(run_dir) -> None:
    """Say on stderr, before the wait, that a run folder without the speeds by heading has them
    computed from the run's inputs (a share of a run's compute, at every call)."""
    from pathlib import Path

    from ..routes.speeds import SPEED_FILE

    folder = Path(run_dir)
    if (folder / "manifest.json").is_file() and not (folder / SPEED_FILE).exists():
        click.echo(f"note: {folder} has no {SPEED_FILE}: computing the speeds by heading from the run's inputs "
                   "(map with --by-heading to write them once for a folder routed many times)", err=True)


def fail(exc: Exception):
    """Print ``error: <message>`` to stderr and exit 2 (our errors) or 1 (anything else)."""
    click.echo(f"error: {exc}", err=True)
    sys.exit(2 if isinstance(exc, NgnrmmError) else 1)
