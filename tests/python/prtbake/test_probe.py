"""prtbake.Probe against the CLI's `project` (the same code: equal to the bit) and identities."""
import numpy as np
import pytest

import prtbake
from conftest import PROBE, cli_project


def rgb_of(cli_json):
    return np.array([c["rgb"] for c in cli_json["coefficients"]], dtype=np.float64)


@pytest.mark.parametrize("convention", ["openexr", "blender"])
def test_sh_equals_cli_project(convention):
    got = prtbake.Probe.load(PROBE, convention=convention).sh(4)
    assert got.shape == (16, 3) and got.dtype == np.float64 and got.flags.c_contiguous
    # serde_json prints the shortest round-trip text of each f64: equal to the bit.
    np.testing.assert_array_equal(got, rgb_of(cli_project(PROBE, 4, "--convention", convention)))


def test_from_image_equals_load_and_rotation_commutes():
    p = prtbake.Probe.load(PROBE, convention="blender")
    img = p.image
    assert img.shape[2] == 3 and img.dtype == np.float32
    q = prtbake.Probe.from_image(img, convention="blender")
    # The same sanitised pixels, the same projection code.
    np.testing.assert_array_equal(q.sh(3), p.sh(3))
    r = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_array_equal(p.rotated(r).sh(3), prtbake.sh.rotate(p.sh(3), r))
    # Irradiance truncation is a per-band energy figure: rotation-invariant and decreasing.
    assert p.band_truncation(2) > p.band_truncation(3) > p.band_truncation(5) >= 0


def test_probe_errors():
    with pytest.raises(FileNotFoundError) as e:
        prtbake.Probe.load("no/such/probe.exr")
    assert isinstance(e.value, prtbake.MissingFileError) and e.value.exit_code == 3
    assert "no/such/probe.exr" in str(e.value)
    with pytest.raises(ValueError) as e:
        prtbake.Probe.load(PROBE, layout="sideways")
    assert isinstance(e.value, prtbake.UsageError) and "sideways" in str(e.value)
    with pytest.raises(TypeError, match="image"):
        prtbake.Probe.from_image(np.zeros((4, 8, 3), dtype=np.int32))
    with pytest.raises(ValueError, match="image"):
        prtbake.Probe.from_image(np.zeros((4, 8, 4), dtype=np.float32))
    bad = np.ones((8, 16, 3), dtype=np.float32)
    bad[2, 3, 1] = np.nan
    with pytest.raises(prtbake.DataError):
        prtbake.Probe.from_image(bad)
    assert prtbake.Probe.from_image(bad, bad_pixels="zero").bad_pixels_changed["non_finite"] == 1
