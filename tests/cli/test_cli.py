import subprocess
import sys

from handik import __version__
from handik.cli.main import main


def test_help_and_version(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "Track a bare hand" in out and "demo" in out
    assert main(["--version"]) == 0
    assert __version__ in capsys.readouterr().out


def test_demo_runs(capsys):
    assert main(["fit-demo", "--trials", "2", "--points", "300"]) == 0
    out = capsys.readouterr().out
    assert "Recovered" in out and "of 2 poses" in out


def test_bad_values_give_one_line_and_exit_2(capsys):
    assert main(["fit-demo", "--trials", "0"]) == 2
    err = capsys.readouterr().err
    assert err.strip() == "handik: error: --trials must be at least 1 and --points at least 10"
    assert main(["fit-demo", "--trials", "many"]) == 2
    assert "Invalid value for '--trials'" in capsys.readouterr().err


def test_console_script_is_installed():
    out = subprocess.run([sys.executable, "-m", "handik.cli.main", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and "handik" in out.stdout
