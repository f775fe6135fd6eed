"""Point-to-plane ICP between keyframe point clouds with open3d (the legacy API: faster on the CPU).

Clouds are (N, 3) points in each keyframe's body frame (m). The result is the
relative pose T_target_source, the 6x6 information matrix of the estimate on
the tangent space (omega, rho) (open3d's point-to-plane Gauss-Newton Hessian,
same ordering as gtsam's Pose3), the fitness (fraction of matched points) and
the inlier RMSE. On a near-planar wall the in-plane directions are weakly
observed, and the information matrix says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Registration:
    T_target_source: np.ndarray
    information: np.ndarray
    fitness: float
    rmse_m: float


def _cloud(points: np.ndarray, voxel_m: float, normal_radius_m: float):
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(
        o3d.utility.Vector3dVector(np.asarray(points, dtype=np.float64))
    )
    if voxel_m > 0:
        cloud = cloud.voxel_down_sample(voxel_m)
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=normal_radius_m, max_nn=30))
    return cloud


def register(
    source_points: np.ndarray,
    target_points: np.ndarray,
    initial_T_target_source: np.ndarray,
    max_correspondence_m: float = 0.02,
    voxel_m: float = 0.01,
    iterations: int = 30,
) -> Registration:
    """Point-to-plane ICP of source onto target, starting from the initial relative pose."""
    import open3d as o3d

    if len(source_points) < 50 or len(target_points) < 50:
        raise ValueError("source_points and target_points need at least 50 points each")
    source = _cloud(source_points, voxel_m, 3 * voxel_m)
    target = _cloud(target_points, voxel_m, 3 * voxel_m)
    result = o3d.pipelines.registration.registration_icp(
        source,
        target,
        max_correspondence_m,
        np.asarray(initial_T_target_source, dtype=np.float64),
        o3d.pipelines.registration.TransformationEstimationPointToPlane(),
        o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=iterations),
    )
    information = o3d.pipelines.registration.get_information_matrix_from_point_clouds(
        source, target, max_correspondence_m, result.transformation
    )
    return Registration(
        np.asarray(result.transformation),
        np.asarray(information),
        float(result.fitness),
        float(result.inlier_rmse),
    )
