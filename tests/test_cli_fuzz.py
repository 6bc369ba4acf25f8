"""Every subcommand, fed bad arguments: missing, empty, binary and wrong-kind files, folders where
files belong, odd names and out-of-range numbers. Each ends with an ``error:`` line and exit status
2, never a traceback (hypothesis draws the combinations; each argument list carries at least one
bad piece, so nothing here runs a plant for long)."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil_plant.cli import main

#: the bad files every command may be handed, by the name the templates use
BAD_FILES: dict[str, bytes | None] = {
    "missing.yaml": None,  # never written
    "empty.yaml": b"",
    "binary.yaml": b"\x00\xff\xfe\x01garbage\x00",
    "list.yaml": b"- 1\n- 2\n",
    "scalar.yaml": b"3.5\n",
    "unknown_plant.yaml": b"plant: nosuch\n",
    "broken.yaml": b"plant: hst\nparams: {J_kgm2: [\n",
    "empty.csv": b"",
    "header_only.csv": b"time_s,valve_current_mA\n",
    "text.csv": b"time_s,valve_current_mA\nfoo,bar\n",
    "binary.csv": b"\x00\x01\x02\xff" * 64,
    "empty.log": b"",
    "garbage.log": b"(not a candump line\n\x00\x01",
    "empty.dbc": b"",
    "garbage.dbc": b"BO_ this is not a DBC\n\x00",
    "folder": None,  # a directory
}
BAD_NAMES = ("", " ", "nosuch", "hts", "a:b", "../", "h\u00e9llo", "-", "1e999")
BAD_NUMBERS = ("-1", "0", "nan", "inf", "abc", "1e999", "")


def _files(tmp: Path) -> dict[str, str]:
    paths = {}
    for name, content in BAD_FILES.items():
        path = tmp / name
        if name == "folder":
            path.mkdir(exist_ok=True)
        elif content is not None and not path.exists():
            path.write_bytes(content)
        paths[name] = str(path)
    return paths


def _bad_path() -> st.SearchStrategy[str]:
    return st.sampled_from(sorted(BAD_FILES))


def _arg() -> st.SearchStrategy[tuple[str, str]]:
    """("file", name) or ("text", value): a bad file, a bad name or a bad number."""
    return st.one_of(
        _bad_path().map(lambda name: ("file", name)),
        st.sampled_from(BAD_NAMES + BAD_NUMBERS).map(lambda text: ("text", text)),
    )


# Each template takes one bad argument in the slot ``{}``; the rest is valid, so the bad piece is
# what the command must refuse. ``{out}`` is a writable path in the test's folder.
TEMPLATES: tuple[tuple[str, ...], ...] = (
    ("run", "{}", "--simulated-time", "--duration", "0.01"),
    ("run", "hst", "--simulated-time", "--duration", "0.01", "--faults", "{}"),
    ("run", "hst", "--simulated-time", "--duration", "{}"),
    ("run", "hst", "--simulated-time", "--duration", "0.01", "--rate-hz", "{}"),
    ("simulate", "{}", "--duration", "0.01", "--out", "{out}"),
    ("simulate", "hst", "--scenario", "{}", "--out", "{out}"),
    ("simulate", "hst", "--set", "{}", "--duration", "0.01", "--out", "{out}"),
    ("simulate", "hst", "--faults", "{}", "--duration", "0.01", "--out", "{out}"),
    ("accept", "{}", "--controller", "reference", "--no-plots"),
    ("accept", "hst_speed", "--controller", "{}", "--no-plots"),
    ("accept", "hst_speed", "--controller", "reference", "--config", "{}", "--no-plots"),
    ("diagnose", "{}", "--measured", "header_only.csv"),
    ("diagnose", "hst", "--measured", "{}"),
    ("diagnose", "hst", "--measured", "text.csv", "--held-out-fraction", "{}"),
    ("plot", "{}", "--out", "{out}"),
    ("plot", "empty.log", "--dbc", "{}", "--out", "{out}"),
    ("dbc", "--dbc", "{}"),
    ("dbc", "--plant", "{}"),
    ("dbc", "--bus-load", "{}"),
    ("rigs", "{}"),
    ("campaign", "{}", "--out", "{out}"),
    ("campaign", "hst_tolerance_mc", "--out", "{out}", "--workers", "{}"),
    ("bench", "{}"),
)

#: (template, bad argument) pairs that are not bad input after all: the argument is valid there
VALID_THERE = {
    (("rigs", "{}"), ("text", "")),  # `rigs ""` is `rigs`: every rig
    (("dbc", "--plant", "{}"), ("text", "")),
}


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    return _files(tmp_path_factory.mktemp("bad"))


@settings(
    max_examples=120,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(template=st.sampled_from(TEMPLATES), bad=_arg())
def test_every_command_refuses_bad_arguments_with_an_error_line_and_status_2(
    template: tuple[str, ...],
    bad: tuple[str, str],
    bad_files: dict[str, str],
    capsys: pytest.CaptureFixture[str],
) -> None:
    if (template, bad) in VALID_THERE:
        return
    kind, value = bad
    folder = Path(bad_files["folder"]).parent
    argument = bad_files[value] if kind == "file" else value
    argv = []
    for part in template:
        if part == "{}":
            argv.append(argument)
        elif part == "{out}":
            argv.append(str(folder / "out" / "result.csv"))
        else:
            argv.append(bad_files.get(part, part))
    try:
        status = main(argv)
    except SystemExit as exit_:  # argparse's own refusal of a malformed argument
        status = exit_.code if isinstance(exit_.code, int) else 2
    err = capsys.readouterr().err
    assert "Traceback" not in err, (argv, err)
    assert status == 2, (argv, status, err)
    assert "error:" in err, (argv, err)
    # ours begin with it; argparse's say usage first, then `hil-plant <cmd>: error: ...`
    assert err.startswith("error: ") or err.startswith("usage: "), (argv, err)
