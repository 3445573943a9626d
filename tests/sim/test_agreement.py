"""Two renders' agreement (sim/agreement.py): independent noise agrees, a bias or extra noise
does not, bad inputs are refused."""

import numpy as np
import pytest

from scenes.errors import InputError
from sim.agreement import image_agreement


def _pair(rng, noise, shape=(120, 160)):
    base = rng.uniform(0.2, 2.0, size=shape)
    return base * (1 + noise * rng.standard_normal(shape)), base * (1 + noise * rng.standard_normal(shape))


def test_independent_noise_agrees_and_its_median_is_the_expected_one(rng):
    a, b = _pair(rng, 0.01)
    out = image_agreement(a, b, np.ones(a.shape, bool), noise=0.01)
    assert out["agree"] and out["mean_ratio"] == pytest.approx(1.0, abs=1e-3)
    assert out["median_relative_difference"] == pytest.approx(out["expected"], rel=0.05)
    assert out["expected"] == pytest.approx(0.6745 * np.sqrt(2) * 0.01)


def test_a_bias_or_thrice_the_noise_disagrees(rng):
    a, b = _pair(rng, 0.01)
    mask = np.ones(a.shape, bool)
    biased = image_agreement(a, 1.03 * b, mask, noise=0.01)
    assert not biased["agree"] and biased["mean_ratio"] == pytest.approx(1.03, abs=2e-3)
    noisy_a, noisy_b = _pair(rng, 0.03)
    assert not image_agreement(noisy_a, noisy_b, mask, noise=0.01)["agree"]


def test_only_the_mask_counts(rng):
    a, b = _pair(rng, 0.01)
    mask = np.zeros(a.shape, bool)
    mask[:60] = True
    b[60:] = 0.0  # unlit there: not compared
    assert image_agreement(a, b, mask, noise=0.01)["pixels"] == mask.sum()


def test_bad_inputs_are_refused(rng):
    a, b = _pair(rng, 0.01)
    with pytest.raises(InputError, match="expected two \\(H, W\\) images"):
        image_agreement(a, b[:10], np.ones(a.shape, bool), noise=0.01)
    with pytest.raises(InputError, match="expected at least 100"):
        image_agreement(a, b, np.zeros(a.shape, bool), noise=0.01)
