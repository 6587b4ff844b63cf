"""Shared CLI helpers: turning library errors into messages and exit codes."""

from __future__ import annotations

import sys

import click

from ..errors import NgnrmmError


def echo_warnings(warnings):
    """Print each warning of a command to stderr."""
    for w in warnings:
        click.echo(f"warning: {w}", err=True)


def fail(exc: Exception):
    """Print ``error: <message>`` to stderr and exit 2 (our errors) or 1 (anything else)."""
    click.echo(f"error: {exc}", err=True)
    sys.exit(2 if isinstance(exc, NgnrmmError) else 1)
