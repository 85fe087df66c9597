from handik.run.warmup import warm_up


def test_warm_up_runs_every_method(model):
    assert warm_up(model) > 0.0


def test_kernels_need_compiling_in_a_fresh_copy_and_not_here(tmp_path):
    """A fresh copy of the source tree (no numba cache: a first install) needs compiling, even
    after creating the default hand (which compiles two kernels); this tree, warmed up, does not.
    In a subprocess: the copy's modules must be the ones imported."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    import handik
    from handik.run.warmup import kernels_need_compiling

    warm_up()
    assert not kernels_need_compiling()
    src = Path(handik.__file__).resolve().parent
    shutil.copytree(src, tmp_path / "src" / "handik", ignore=shutil.ignore_patterns("__pycache__"))
    code = ("from handik.hand.model import HandModel; HandModel.default(); "
            "from handik.run.warmup import kernels_need_compiling; print(kernels_need_compiling())")  # fmt: skip
    env = {"PYTHONPATH": str(tmp_path / "src"), "PATH": "/usr/bin:/bin", "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "True"


def test_compile_kernels_is_a_step_of_its_own(monkeypatch):
    """Where the kernels need compiling, the warm-up runs first, said before and after; where not,
    nothing is said or run."""
    import handik.run.warmup as warmup

    said, runs = [], []
    monkeypatch.setattr(warmup, "warm_up", lambda *a, **k: runs.append(1) or 42.0)
    monkeypatch.setattr(warmup, "kernels_need_compiling", lambda: True)
    assert warmup.compile_kernels(said.append) == 42.0
    assert said == ["compiling kernels, first run only (about a minute on 2 cores; later runs load them) ...",
                    "compiled the kernels in 42 s"]  # fmt: skip
    assert runs == [1]
    monkeypatch.setattr(warmup, "kernels_need_compiling", lambda: False)
    said.clear()
    assert warmup.compile_kernels(said.append) is None and said == [] and runs == [1]
