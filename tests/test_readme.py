"""README.md as users read it: short, every command it shows parses with the real command
lines (each tool's own tests run them), every Python block runs as written."""

import os
import re
import shlex
import subprocess
import sys
from importlib.metadata import metadata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _blocks(language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```", README, flags=re.S | re.M)


def _commands() -> list[list[str]]:
    out = []
    for block in _blocks("bash"):
        for line in block.replace("\\\n", " ").splitlines():
            argv = shlex.split(line, comments=True)
            if argv:
                out.append(argv)
    return out


def test_the_readme_fits_a_few_screens_and_shows_the_two_commands():
    assert len(README.splitlines()) <= 300
    assert _commands()[:2] == [["make", "demo"], ["make", "test"]]


@pytest.mark.parametrize("argv", _commands(), ids=lambda argv: " ".join(argv[:3]))
def test_every_command_parses_as_written(argv):
    from dfsu.cli import get_parser as dfsu_parser
    from kitchen_sim.cli import get_parser as sim_parser

    tool = Path(argv[0]).name
    if tool == "make":
        targets = re.findall(r"^([a-z]+):", (ROOT / "Makefile").read_text(), flags=re.M)
        assert argv[1] in targets
    elif tool == "pip":
        extras = metadata("dfsu-kitchen").get_all("Provides-Extra") or []
        wanted = re.search(r"\[(.*)\]", argv[-1])
        assert wanted and set(wanted.group(1).split(",")) <= set(extras)
    else:
        parser = {"dfsu": dfsu_parser, "kitchen-sim": sim_parser}[tool]()
        parser.parse_args(argv[1:])  # a CliError (unknown flag, bad value) fails the test


@pytest.mark.parametrize("code", _blocks("python"), ids=lambda code: code.splitlines()[-1][:40])
def test_every_python_block_runs_as_written(code, tmp_path):
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_every_link_of_the_readme_is_a_file_of_the_repository():
    for target in re.findall(r"\]\(([^)#]+)[^)]*\)", README):
        assert (ROOT / target).exists(), target
