"""Start-up: ``hil-plant --help`` imports no command (only the table of their help lines), a command
imports its own module and no other's, and every command's parser still builds in full."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import pytest

from hil_plant.cli import SUBCOMMANDS, build_parser, requested_command


def _modules_after(argv: list[str]) -> set[str]:
    code = (
        "import json, sys\n"
        "from hil_plant.cli import main\n"
        "try:\n"
        f"    main({argv!r})\n"
        "except SystemExit:\n"
        "    pass\n"
        "sys.stderr.write(json.dumps(sorted(sys.modules)))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=False, timeout=120
    )
    return set(json.loads(done.stderr.strip().splitlines()[-1]))


def test_help_imports_no_command_and_nothing_heavy() -> None:
    loaded = _modules_after(["--help"])
    assert not {m for m in loaded if m.startswith("hil_plant.subcommands.")}
    assert not loaded & {"numpy", "numba", "cantools", "can", "matplotlib", "scipy"}


def test_a_command_imports_its_own_module_only() -> None:
    loaded = _modules_after(["dbc", "--help"])
    commands = {m for m in loaded if m.startswith("hil_plant.subcommands.") and m.count(".") == 2}
    assert commands == {"hil_plant.subcommands.dbc"}
    assert "cantools" not in loaded  # its listing (and cantools) load only when it runs


@pytest.mark.parametrize(
    ("argv", "command"),
    [
        (["run", "hst"], "run"),
        (["--debug", "dbc"], "dbc"),
        (["--help"], None),
        (["nosuch"], None),
        ([], None),
    ],
)
def test_the_command_asked_for_is_the_first_word_that_is_not_an_option(
    argv: list[str], command: str | None
) -> None:
    assert requested_command(argv) == command


def test_every_commands_parser_builds_in_full_with_its_help_line() -> None:
    parser = build_parser(every_command=True)
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert set(action.choices) == set(SUBCOMMANDS)
    listed = {choice.dest: choice.help for choice in action._choices_actions}
    assert listed == {name: line for name, (_, line) in SUBCOMMANDS.items()}
    for name, sub in action.choices.items():
        assert sub.get_default("func") is not None or name == "bench", name
