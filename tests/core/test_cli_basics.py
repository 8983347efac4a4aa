"""The command line's contract: help, one-line errors and exit statuses."""

import subprocess
import sys
import types
from pathlib import Path

import pytest

from video_sprites import cli
from video_sprites.core.errors import Cancelled, VideoSpritesError

REPO = Path(__file__).resolve().parents[2]


def _cli(*args):
    return subprocess.run([sys.executable, str(REPO), *args], capture_output=True, text=True,
                          cwd=REPO, timeout=120)


def test_help_lists_every_subcommand_and_exits_0():
    proc = _cli("--help")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: video_sprites")
    for name in cli.COMMANDS:
        assert name in proc.stdout
    assert proc.stderr == ""


def test_unknown_subcommand_is_one_line_and_exit_2():
    proc = _cli("no-such-command")
    assert proc.returncode == 2
    (line,) = proc.stderr.splitlines()
    assert "no-such-command" in line and line.startswith("video_sprites: error:")
    assert proc.stdout == ""


def test_bad_synth_argument_is_one_line_and_nonzero():
    proc = _cli("synth", "--frames", "abc")
    assert proc.returncode != 0
    (line,) = proc.stderr.splitlines()
    assert line.startswith("video_sprites synth: error:")


@pytest.mark.parametrize("name", sorted(cli.COMMANDS))
def test_every_subcommand_rejects_bad_arguments_in_one_line(name):
    # animate may run on the .blend Blender has open, so no arguments is not an argument error
    for args in (["--no-such-option"], []) if name != "animate" else (["--no-such-option"],):
        proc = _cli(name, *args)
        assert proc.returncode == 2, (name, args, proc.stderr)
        (line,) = proc.stderr.splitlines()
        assert line.startswith(f"video_sprites {name}: error:"), line
    proc = _cli(name, "--help")
    assert proc.returncode == 0 and proc.stdout.startswith(f"usage: video_sprites {name}")


# -- the dispatcher itself, with a small command module ---------------------

def _command_module(run):
    def add_arguments(parser):
        parser.add_argument("--frames", type=int, required=True)

    return types.SimpleNamespace(HELP="A test command.", add_arguments=add_arguments, run=run)


@pytest.fixture
def fake_command(monkeypatch):
    """Replace the command table by one command, ``fake``, whose run() is set by the test."""
    state = {}

    def run(args):
        return state["run"](args)

    # cli loads "video_sprites.cli.commands.<name>"; a module already in sys.modules is used as is.
    monkeypatch.setitem(sys.modules, "video_sprites.cli.commands._test_fake", _command_module(run))
    monkeypatch.setattr(cli, "COMMANDS", {"fake": "_test_fake"})
    return state


def test_command_result_is_the_exit_status(fake_command, capsys):
    seen = []
    fake_command["run"] = lambda args: seen.append(args.frames) or 0
    assert cli.main(["fake", "--frames", "12"]) == 0
    assert seen == [12]
    fake_command["run"] = lambda args: 3
    assert cli.main(["fake", "--frames", "1"]) == 3


def test_bad_argument_value_is_one_line_and_exit_2(fake_command, capsys):
    fake_command["run"] = lambda args: pytest.fail("run() must not be reached")
    assert cli.main(["fake", "--frames", "abc"]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("video_sprites fake: error:") and "abc" in line
    assert cli.main(["fake"]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert "--frames" in line


def test_missing_subcommand_is_one_line_and_exit_2(fake_command, capsys):
    assert cli.main([]) == 2
    assert len(capsys.readouterr().err.splitlines()) == 1


def test_videospriteserror_is_one_line_and_exit_1(fake_command, capsys):
    def run(args):
        raise VideoSpritesError("clip.mp4: frame 7 has no foreground")

    fake_command["run"] = run
    assert cli.main(["fake", "--frames", "7"]) == 1
    captured = capsys.readouterr()
    assert captured.err == "video_sprites fake: error: clip.mp4: frame 7 has no foreground\n"
    assert captured.out == ""


def test_cancel_is_one_line_and_exit_130(fake_command, capsys):
    def run(args):
        raise Cancelled()

    fake_command["run"] = run
    assert cli.main(["fake", "--frames", "1"]) == 130
    (line,) = capsys.readouterr().err.splitlines()
    assert "cancelled" in line


def test_a_bug_is_not_swallowed(fake_command):
    def run(args):
        raise ZeroDivisionError("bug")

    fake_command["run"] = run
    with pytest.raises(ZeroDivisionError):
        cli.main(["fake", "--frames", "1"])
