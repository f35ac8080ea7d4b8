"""The command line: info and convert, --help everywhere, clear errors."""

from __future__ import annotations

import subprocess
import sys

import pytest

from bayesmeteor.cli import main


def test_info_winchcombe(winchcombe_dir, capsys):
    assert main(["info", str(winchcombe_dir)]) == 0
    out = capsys.readouterr().out
    for word in ("AMS100", "UK000X", "Max convergence angle", "GCRS", "len deg"):
        assert word in out


def test_convert_round_trip(winchcombe_dir, tmp_path, capsys):
    js = tmp_path / "w.json"
    assert main(["convert", str(winchcombe_dir), "-o", str(js)]) == 0
    assert main(["convert", str(js), "-o", str(tmp_path / "gfe")]) == 0
    assert main(["info", str(tmp_path / "gfe")]) == 0
    assert "UK000X" in capsys.readouterr().out


def test_error_is_one_line(tmp_path, capsys):
    assert main(["info", str(tmp_path / "missing.json")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("bayesmeteor: error:") and "Traceback" not in err


@pytest.mark.parametrize("args", [["--help"], ["info", "--help"], ["convert", "--help"]])
def test_help(args):
    r = subprocess.run([sys.executable, "-m", "bayesmeteor", *args], capture_output=True,
                       text=True)
    assert r.returncode == 0 and "usage: bayesmeteor" in r.stdout
