from handik.run.warmup import warm_up


def test_warm_up_runs_every_method(model):
    assert warm_up(model) > 0.0
