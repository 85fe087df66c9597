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


def test_evaluate_refuses_a_zero_step_and_options_it_would_ignore(tmp_path, capsys, model):
    """``--step 0`` was "slice step cannot be zero"; the noise options with a RECORDING (which
    has its own noise) were silently ignored."""
    from handik.synthetic.scenarios import scenario
    from handik.synthetic.synth import synthesize

    for command in ("evaluate", "demo"):
        assert main([command, "--step", "0", "--out", str(tmp_path / "r")]) == 2
        assert "'--step': 0 is not in the range x>=1" in capsys.readouterr().err
    synthesize(scenario("spread", model).theta[:2], tmp_path / "rec")
    for option, value in (("--dropout", "0.1"), ("--axial-sigma-m-at-1m", "0.003"), ("--scenario", "fast")):
        assert main(["evaluate", str(tmp_path / "rec"), option, value]) == 2
        assert f"{option}: for a rendered scenario, not for RECORDING" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_evaluate_and_bench_pca_show_progress_on_stderr(capsys):
    """Each long step of evaluate has a progress bar (its label alone where stderr is no
    terminal) on stderr, so --json's stdout stays one JSON object; bench pca names each backend
    as it times it."""
    import json

    assert main(["evaluate", "--scenario", "fast", "--step", "40", "--points", "64", "--json"]) == 0
    printed = capsys.readouterr()
    assert set(json.loads(printed.out)) == {"full", "pca-6", "pca-refine", "adaptive-3+3", "adaptive-3+6",
                                            "adaptive-soft-3+3"}  # fmt: skip
    assert "rendering and segmenting 3 frames of 'fast'" in printed.err and "tracking with 6 methods" in printed.err
    assert main(["bench", "pca", "--repeats", "5", "--sizes", "100"]) == 0
    err = capsys.readouterr().err
    backends = ("svd", "evd", "em", "incremental", "warm")
    assert [line.strip() for line in err.splitlines()] == [f"timing {b} ..." for b in backends]


def test_help_texts_say_what_the_options_are(capsys):
    """fit-demo's help spoke of a demo that "comes with the tracker"; --init auto vs automatic was
    unexplained; the extras are named as a clone installs them."""
    assert main(["fit-demo", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "is `handik demo`" in text and "comes with the tracker" not in text
    assert main(["track", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "automatic: searched for in the first frame" in text and "else automatic" in text
    assert 'pip install ".[viewer]" in a clone' in text and 'pip install ".[video]" in a clone' in text
