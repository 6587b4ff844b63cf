"""The CLI as documented: every option has help, the README's Commands block lists exactly the
options of ``--help``, and the README's run configuration is configs/sample.yaml's run."""

import re
from pathlib import Path

import click
import pytest
import yaml
from click.testing import CliRunner

from ngnrmm_map.cli.main import cli
from ngnrmm_map.config import ResolvedRun, RunConfig

REPO = Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text(encoding="utf-8")
HELP = {"-h", "--help"}
_OPTION = re.compile(r"(?<![\w-])(--?[A-Za-z][\w-]*)")


def _block(section: str, lang: str) -> str:
    """The first ```lang block after the README heading ``section``."""
    i = README.index(f"\n## {section}")
    m = re.compile(rf"```{lang}\n(.*?)```", re.S).search(README, i)
    assert m is not None, section
    return m.group(1)


def _readme_commands() -> dict:
    """Options per command in the README's Commands block (None: the group's own line)."""
    found, cmd = {}, None
    for line in _block("Commands", "sh").splitlines():
        line = line.split("#", 1)[0]
        if line.startswith("ngnrmm-map"):
            words = line.split()
            cmd = words[1] if len(words) > 1 and words[1] in cli.commands else None
            found.setdefault(cmd, set())
        elif not line.startswith(" "):
            continue
        found[cmd] |= set(_OPTION.findall(line.removeprefix(f"ngnrmm-map {cmd or ''}")))
    return found


def _options(cmd: click.Command) -> list[click.Option]:
    return [p for p in cmd.params if isinstance(p, click.Option)]


def _names(cmd: click.Command) -> set:
    return {o for p in _options(cmd) for o in (*p.opts, *p.secondary_opts)}


def _help_text(*args) -> str:
    r = CliRunner().invoke(cli, [*args, "--help"])
    assert r.exit_code == 0, r.output
    return r.output


def _help_options(text: str) -> set:
    """Options listed in the Options section of a --help text."""
    section = text.split("\nOptions:\n", 1)[1].split("\nCommands:\n", 1)[0]
    return {o for line in section.splitlines() if line.startswith("  -")
            for o in _OPTION.findall(re.split(r"\s{2,}", line.strip(), maxsplit=1)[0])}


def test_every_option_has_help():
    missing = [f"{name or 'ngnrmm-map'} {'/'.join(p.opts)}" for name, cmd in [(None, cli), *cli.commands.items()]
               for p in _options(cmd) if not (p.help or "").strip()]
    assert not missing, missing
    assert all((cmd.help or "").strip() for cmd in cli.commands.values())


def test_readme_commands_match_help():
    readme = _readme_commands()
    assert set(readme) == {None, *cli.commands}, "a command is missing from the README's Commands block"
    assert readme[None] == _names(cli) | HELP == _help_options(_help_text())
    for name, cmd in cli.commands.items():
        listed = _help_options(_help_text(name))
        assert listed == _names(cmd) | HELP, name                 # --help shows every option
        assert readme[name] - HELP == listed - HELP, (name, sorted(readme[name] ^ (listed - HELP)))


def test_readme_run_configuration_is_the_sample():
    text = _block("Run configuration", "yaml")
    readme = RunConfig.model_validate(yaml.safe_load(text))
    sample = RunConfig.model_validate(yaml.safe_load((REPO / "configs" / "sample.yaml").read_text()))
    assert readme == sample
    run = ResolvedRun(REPO / "configs" / "readme.yaml", readme)   # relative paths as from configs/
    for name in ("dem", "uscs", "moisture", "density", "temperature", "layer_depth"):
        assert run.input_path(name).is_file(), name
    assert run.vehicle_path.is_file() and run.database_path.is_file()
    assert run.vehicle.name == "light_utility_4x4"


@pytest.mark.parametrize("key", ["vehicle", "database"])
def test_readme_names_the_packaged_values(key):
    """The README's YAML block shows the packaged names, not repository paths."""
    assert yaml.safe_load(_block("Run configuration", "yaml"))[key] in ("light_utility_4x4", "default")
