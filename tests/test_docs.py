"""The documents are executable: every example in README.md and docs/*.md runs.

- ```` ```python ```` blocks run in order, one namespace per document; blocks
  written as ``>>>`` sessions are doctests, so every output they show is
  checked. A block that cannot run on its own (it needs a results store, say)
  is fenced ```` ```python no-run ```` and is only shown.
- ```` ```console ```` blocks are shell sessions: each ``$ command`` runs with
  bash in a temporary folder (one per document, so files made by one block
  serve the next), and what it prints (stdout and stderr) must match the
  lines shown; a line ``...`` stands for any number of lines, and ``...``
  within a line for any text.
- ```` ```json ```` and ```` ```toml ```` blocks of docs/scene-format.md are
  valid scenes.
- Links to files of the repository lead to files that exist, the figures of
  docs/equations.md are the ones ``make figures`` draws, and nothing tracked
  points outside the repository.
"""

from __future__ import annotations

import doctest
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from impactbench.scene import scene_from_dict

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("**/*.md"))]
_FENCE = re.compile(r"^```(\w+)([^\n]*)\n(.*?)^```", re.MULTILINE | re.DOTALL)


def _blocks(path: Path, language: str) -> list[tuple[int, str]]:
    """(line number, text) of each fenced block of ``language`` in ``path``, except
    those whose fence says ``no-run`` (```` ```python no-run ````)."""
    text = path.read_text(encoding="utf-8")
    return [
        (text.count("\n", 0, match.start()) + 2, match.group(3))
        for match in _FENCE.finditer(text)
        if match.group(1) == language and "no-run" not in match.group(2).split()
    ]


def _with(language: str) -> list[Path]:
    return [path for path in DOCUMENTS if _blocks(path, language)]


def _name(path: Path) -> str:
    return str(path.relative_to(ROOT))


@pytest.mark.parametrize("path", _with("python"), ids=_name)
def test_python_examples_run_and_show_their_outputs(path: Path) -> None:
    namespace: dict[str, object] = {"__name__": "__docs__"}
    parser = doctest.DocTestParser()
    flags = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    for line, code in _blocks(path, "python"):
        where = f"{_name(path)}:{line}"
        if ">>>" not in code:
            exec(compile(code, where, "exec"), namespace)
            continue
        test = parser.get_doctest(code, namespace, where, str(path), line - 1)
        report: list[str] = []
        runner = doctest.DocTestRunner(optionflags=flags)
        result = runner.run(test, out=report.append, clear_globs=False)
        assert result.failed == 0, "".join(report)
        namespace.update(test.globs)  # a DocTest runs on a copy: carry its names to the next block


def _session(code: str) -> list[tuple[str, list[str]]]:
    """The (command, shown output lines) pairs of a console block; a command
    continues over lines ending in a backslash and over here-documents."""
    steps: list[tuple[str, list[str]]] = []
    lines = code.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if not line.startswith("$ "):
            steps[-1][1].append(line)
            i += 1
            continue
        command = [line[2:]]
        heredoc = re.search(r"<<-?\s*'?(\w+)'?", line)
        while command[-1].endswith("\\") or heredoc:
            i += 1
            command.append(lines[i])
            if heredoc and lines[i].strip() == heredoc.group(1):
                heredoc = None
        steps.append(("\n".join(command), []))
        i += 1
    return steps


def _line_pattern(line: str) -> str:
    if line == "...":
        return r"(?:.*\n)*?"  # any number of lines
    return ".*".join(re.escape(part) for part in line.rstrip().split("...")) + r"\n"


def _matches(shown: list[str], printed: list[str]) -> bool:
    pattern = "".join(_line_pattern(line) for line in shown)
    return re.fullmatch(pattern, "".join(line.rstrip() + "\n" for line in printed)) is not None


@pytest.mark.parametrize("path", _with("console"), ids=_name)
def test_console_examples_print_what_they_show(path: Path, tmp_path: Path) -> None:
    environment = {
        **os.environ,
        "COLUMNS": "100",
        "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
    }
    for line, code in _blocks(path, "console"):
        for command, shown in _session(code):
            done = subprocess.run(
                ["bash", "-c", command],
                cwd=tmp_path,
                env=environment,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
                timeout=300,
            )
            printed = done.stdout.splitlines()
            assert _matches(shown, printed), (
                f"{_name(path)}:{line}: `{command}` printed\n{done.stdout}\ninstead of\n" + "\n".join(shown)
            )


def test_scene_format_examples_are_valid_scenes() -> None:
    path = ROOT / "docs" / "scene-format.md"
    examples = [json.loads(code) for _, code in _blocks(path, "json")]
    examples += [tomllib.loads(code) for _, code in _blocks(path, "toml")]
    assert len(examples) >= 2
    scenes = [scene_from_dict(data) for data in examples]
    assert all(scene == scenes[0] for scene in scenes)  # the JSON and the TOML forms agree


@pytest.mark.parametrize("path", DOCUMENTS, ids=_name)
def test_links_to_repository_files_exist(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    for target in re.findall(r"\]\(([^)#\s]+)", text):
        if re.match(r"[a-z]+:", target):
            continue
        assert (path.parent / target).exists(), f"{_name(path)} links to {target}, which does not exist"


def test_figures_are_the_ones_make_figures_draws(tmp_path: Path) -> None:
    spec = importlib.util.spec_from_file_location("draw_figures", ROOT / "docs" / "figures" / "draw.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    drawn = {path.name: path.read_bytes() for path in module.draw(tmp_path)}
    committed = {path.name: path.read_bytes() for path in (ROOT / "docs" / "figures").glob("*.svg")}
    assert sorted(drawn) == sorted(committed), "run `make figures` and commit docs/figures"
    for name, data in drawn.items():
        assert data == committed[name], f"docs/figures/{name} is out of date: run `make figures`"
        assert b'id="impulse-path"' in data and b'id="no-sliding-line"' in data


@pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(), reason="not a git checkout")
def test_nothing_tracked_points_outside_the_repository() -> None:
    """A clone holds everything it refers to: no path into a sibling folder, and
    the paper cited by its title rather than by a file that is not there."""
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    forbidden = ("../" + "shared", "seeds" + "/")
    offenders = []
    for name in files:
        try:
            text = (ROOT / name).read_text(encoding="utf-8")
        except (UnicodeDecodeError, FileNotFoundError, IsADirectoryError):
            continue
        offenders += [f"{name}: {word}" for word in forbidden if word in text]
    assert not offenders, offenders


def _cli_sections() -> dict[str, str]:
    text = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    parts = re.split(r"^## impactbench (\S+)\n", text, flags=re.MULTILINE)
    return {name: body.split("\n## ")[0] for name, body in zip(parts[1::2], parts[2::2], strict=True)}


def _option_rows(section: str) -> dict[str, str]:
    """Option -> its default cell, from the table rows of a section that start with an option."""
    rows = {}
    for line in section.splitlines():
        if line.startswith("| `-"):
            cells = [cell.strip() for cell in re.split(r"(?<!\\)\|", line)[1:-1]]
            match = re.match(r"`(-[-\w]+)", cells[0])
            assert match, line
            rows[match.group(1)] = cells[1]
    return rows


def test_cli_reference_tables_match_the_parser() -> None:
    """Each ``## impactbench NAME`` section of docs/cli.md names a real sub-command
    and documents each of its options, a literal default being the parser's; the
    sub-commands of ``impactbench.commands`` all have a section."""
    import argparse

    from impactbench.cli import _parser

    (subparsers,) = [a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction)]
    sections = _cli_sections()
    assert {"solve", "compare", "scenarios", "bench", "serve"} <= set(sections)
    for name, body in sections.items():
        assert name in subparsers.choices, f"docs/cli.md documents {name!r}, which is no sub-command"
        rows = _option_rows(body)
        options = [a for a in subparsers.choices[name]._actions if a.option_strings and a.dest != "help"]
        for action in options:
            option = max(action.option_strings, key=len)
            assert option in rows, f"docs/cli.md: impactbench {name} does not document {option}"
            if rows[option].startswith("`"):  # a literal default must be the parser's
                assert rows[option] == f"`{action.default}`", f"impactbench {name} {option}"
        assert set(rows) <= {max(a.option_strings, key=len) for a in options}, f"{name}: documents unknown options"
