import numpy as np
import pytest

from handik.hand.collision import self_penetration
from handik.hand.layout import POSTURE_NAMES
from handik.synergy.corpus import DEFAULT_SIZE, FAMILIES, _generate, default_corpus, default_postures
from handik.synergy.pca import SynergyModel


def _column(name):
    return POSTURE_NAMES.index(name)


def test_default_corpus_is_deterministic_cached_and_read_only():
    corpus = default_corpus()
    assert corpus.postures.shape == (DEFAULT_SIZE, 20) and DEFAULT_SIZE >= 5000
    assert default_corpus() is corpus  # lru_cache
    again = _generate.__wrapped__(DEFAULT_SIZE, corpus.seed, 1e-3)  # regenerated, not cached
    np.testing.assert_array_equal(again.postures, corpus.postures)
    np.testing.assert_array_equal(again.family, corpus.family)
    assert not np.array_equal(default_corpus(seed=1).postures, corpus.postures)
    assert not corpus.postures.flags.writeable and not corpus.family.flags.writeable
    assert default_postures() is corpus.postures


def test_every_family_is_present_in_the_documented_proportions():
    counts = np.bincount(default_corpus().family, minlength=len(FAMILIES))
    assert counts.tolist() == [420, 360, 480, 540, 660, 360, 240, 600, 360, 300, 360, 600, 720]
    assert len(default_corpus(n=13).postures) == 13
    with pytest.raises(ValueError, match="at least 13 postures, got n=12"):
        default_corpus(n=12)


def test_postures_lie_within_the_default_limits(model):
    postures = default_corpus().postures
    assert np.all(postures >= model.lower[6:]) and np.all(postures <= model.upper[6:])
    assert np.all(np.isfinite(postures))


def test_sampled_postures_are_physically_valid(model):
    corpus = default_corpus()
    rows = np.random.default_rng(7).choice(len(corpus.postures), 600, replace=False)
    theta = np.zeros((600, 26))
    theta[:, 6:] = corpus.postures[rows]
    depth = self_penetration(model, theta)
    # measured on all 6000: 0.2 % penetrate by more than 1 mm (transitions whose clean blend does)
    assert np.mean(depth > 1e-3) <= 0.01


def test_couplings_are_visible_in_the_data():
    corpus = default_corpus()
    C = np.corrcoef(corpus.postures.T)
    for finger in ("index", "middle", "ring", "pinky"):  # DIP follows PIP
        assert C[_column(f"{finger}_dip_flex"), _column(f"{finger}_pip_flex")] > 0.95
    for a, b in (("middle", "ring"), ("ring", "pinky")):  # neighbours flex together
        assert C[_column(f"{a}_mcp_flex"), _column(f"{b}_mcp_flex")] > 0.9
    fist = corpus.family == FAMILIES.index("fist")
    ratio = corpus.postures[fist, _column("middle_dip_flex")] / corpus.postures[fist, _column("middle_pip_flex")]
    assert 0.6 < np.median(ratio) < 0.75
    spread = corpus.family == FAMILIES.index("spread")  # index towards the thumb, pinky away
    assert np.all(corpus.postures[spread, _column("index_mcp_abd")] > 0)
    assert np.all(corpus.postures[spread, _column("pinky_mcp_abd")] < 0)


def test_spectrum_is_that_of_natural_postures():
    model = SynergyModel.fit(default_corpus().postures)
    # about 90 % in few components, as the paper reports for real databases (SMRB14: six)
    np.testing.assert_allclose(model.explained_variance_ratio_[0], 0.740, rtol=0, atol=0.01)
    assert model.cumulative_variance_ratio_[5] > 0.9
    assert model.cumulative_variance_ratio_[0] < 0.85  # more than one synergy
