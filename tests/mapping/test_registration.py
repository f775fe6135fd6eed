"""open3d point-to-plane ICP between keyframe clouds."""

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from travmap.frames import make_transform, so3_exp
from travmap.mapping.registration import register


def test_icp_recovers_a_known_offset_on_a_textured_surface():
    rng = np.random.default_rng(0)
    n = 200
    z = gaussian_filter(rng.standard_normal((n, n)), 6.0) * 0.05  # bumps of centimetres
    x, y = np.meshgrid(np.arange(n) * 0.005, np.arange(n) * 0.005)
    target = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    true = make_transform(so3_exp([0.0, 0.0, 0.01]), (0.004, -0.003, 0.002))
    source = (target - true[:3, 3]) @ true[:3, :3]  # source = true^-1 applied to the target
    result = register(
        source, target, np.eye(4), max_correspondence_m=0.03, voxel_m=0.005, iterations=60
    )
    assert result.fitness > 0.9
    np.testing.assert_allclose(result.T_target_source[:3, 3], true[:3, 3], atol=5e-4)
    assert result.information.shape == (6, 6) and np.all(np.linalg.eigvalsh(result.information) > 0)


def test_too_few_points_is_a_clear_error():
    with pytest.raises(ValueError, match="at least 50 points"):
        register(np.zeros((10, 3)), np.zeros((100, 3)), np.eye(4))
