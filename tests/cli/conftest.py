"""The CLI tests check what each command prints, line by line: the kernels are compiled once
before them (where they are not yet), so that no test's output holds the first run's
"compiling kernels" step, whichever test runs first."""

import pytest


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels():
    from handik.run.warmup import compile_kernels

    compile_kernels(lambda text: None)
