"""The README's Python example runs as written, on a recording made as it says."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def python_example() -> str:
    """The first ``python`` code block under "Use it from Python"."""
    section = README.read_text().split("## Use it from Python", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S)[1]


def test_readme_example_tracks_a_recording(model, tmp_path, monkeypatch, capsys):
    from handik.synthetic.scenarios import scenario
    from handik.synthetic.synth import synthesize

    synthesize(scenario("spread", model).theta[:6], tmp_path / "recording")  # what handik synth writes
    monkeypatch.chdir(tmp_path)
    exec(compile(python_example(), str(README), "exec"), {})
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 6 and lines[0].startswith("0 initialised") and lines[1].startswith("1 ok")
    assert all(" mm [" in line for line in lines)
