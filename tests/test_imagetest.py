# SPDX-License-Identifier: GPL-3.0-or-later
"""The image-comparison helpers themselves: statistics, non-finite counts, failure pictures."""

import numpy as np
import pytest

from imagetest import FAILURES, assert_image_close, image_stats, nonfinite_pixels

pytestmark = pytest.mark.numpy  # no Blender file: see conftest


def test_statistics_per_channel():
    expected = np.zeros((4, 4, 3))
    actual = expected.copy()
    actual[0, 0] = (0.5, 0.0, 0.25)
    stats = image_stats(actual, expected)
    assert stats.max_error == 0.5 and stats.max_per_channel == (0.5, 0.0, 0.25)
    assert stats.rmse == pytest.approx(np.sqrt((0.25 + 0.0625) / 48))
    assert stats.psnr == pytest.approx(-20 * np.log10(stats.rmse))
    assert image_stats(expected, expected).psnr == float("inf")


def test_nonfinite_pixels_are_counted_and_fail_by_default():
    image = np.zeros((3, 3, 3))
    image[0, 0, 1] = np.nan
    image[1, 1] = np.inf
    assert nonfinite_pixels(image) == (1, 1)
    with pytest.raises(AssertionError, match="1 NaN and 1 inf pixels"):
        assert_image_close(image, np.zeros((3, 3, 3)), name="nonfinite", max_error=1.0)
    assert_image_close(image, np.zeros((3, 3, 3)), name="nonfinite-allowed", max_error=1.0, nonfinite=2)


def test_failure_writes_a_picture_and_names_it():
    expected = np.linspace(0, 1, 48).reshape(4, 4, 3)
    actual = expected + 0.01
    path = FAILURES / "helper-self-test.png"
    path.unlink(missing_ok=True)
    with pytest.raises(AssertionError, match="helper-self-test.png") as failure:
        assert_image_close(actual, expected, name="helper-self-test", max_error=1e-3)
    assert "max error 0.01" in str(failure.value)
    assert path.read_bytes().startswith(b"\x89PNG")
    path.unlink()
    mask = np.zeros((4, 4), bool)
    assert_image_close(actual, expected, name="masked", max_error=1e-3, mask=mask)  # nothing compared
