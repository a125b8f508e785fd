"""The README's Python example runs and prints what its comments say."""

import contextlib
import io
import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


@pytest.mark.slow
def test_readme_python_example_prints_what_it_says():
    block = re.search(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.S).group(1)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(block, "README.md", "exec"), {})
    lines = out.getvalue().splitlines()
    assert lines[0] == "GT+RF 6 1.0"
    comment = " ".join(c.strip("# ").strip() for c in block.splitlines() if c.startswith("#"))
    assert lines[1] == comment


def _shell_examples() -> list[tuple[str, str]]:
    """(command, comment) of every ``python -m lgp`` line of the README's usage block."""
    text = README.read_text(encoding="utf-8")
    usage = text.split("## Using it", 1)[1]
    block = re.search(r"```bash\n(.*?)```", usage, re.S).group(1)
    out = []
    for line in block.splitlines():
        if line.startswith("python -m lgp "):
            command, _, comment = line.partition("#")
            out.append((command.strip(), comment.strip()))
    return out


EXAMPLES = _shell_examples()
LONG_S = 30
"""Examples whose comment states a run of at least this many seconds ("~60 s"; best mode proves
every alternative): parsed and checked by the suite, not solved (it stays under 10 minutes)."""


def _long(example) -> bool:
    command, comment = example
    stated = re.search(r"~(\d+) s", comment)
    return "--mode best" in command or (stated is not None and int(stated.group(1)) >= LONG_S)


def _argv(command: str, tmp_path) -> list[str]:
    argv = command.split()[3:]
    if "--out" in argv:   # write into the test's directory, not into results/
        argv[argv.index("--out") + 1] = str(tmp_path / "out")
    return argv


def test_the_readme_shows_examples_of_every_command():
    commands = {c.split()[3] for c, _ in EXAMPLES}
    assert {"solve", "show"} <= commands and len(EXAMPLES) >= 10


@pytest.mark.parametrize("command,comment", EXAMPLES, ids=[c for c, _ in EXAMPLES])
def test_every_readme_example_is_valid_input(command, comment, tmp_path):
    """Each example's flags, names and files are accepted (the same checks ``main`` runs first)."""
    from lgp.__main__ import _parser
    from lgp.cli_commands import _check_flags, _problem

    args = _parser().parse_args(_argv(command, tmp_path))
    if args.command == "solve":
        _check_flags(args)
        if args.target != "problems/my_problem.toml":   # the README's placeholder for a user's file
            _problem(args)


@pytest.mark.slow
@pytest.mark.parametrize("command,comment", [e for e in EXAMPLES if e[0].split()[3] == "solve"
                                             and not _long(e)
                                             and "my_problem" not in e[0]],
                         ids=lambda v: v if v.startswith("python") else "")
def test_every_readme_solve_example_does_what_its_comment_says(command, comment, tmp_path, capsys):
    from lgp.__main__ import main

    code = main(_argv(command, tmp_path))
    out = capsys.readouterr().out
    if comment.startswith("no plan"):
        assert code == 1 and "no plan found" in out
        return
    assert code == 0, out
    claimed = re.match(r"([A-Z]{2}(?:\+[A-Z]{2}(?:\([A-Z]\))?)?)(?:, (\d+) steps)?", comment)
    assert claimed, f"the comment {comment!r} names no strategy"
    strategy, steps = claimed.groups()
    assert f"strategy {strategy}:" in out
    if steps is not None:
        assert f"strategy {strategy}: {steps} steps" in out
