"""Pinhole geometry facts, without MuJoCo."""

import numpy as np

from perception.camera_geometry import CameraExtrinsics, CameraIntrinsics, deproject_pixels, project_points


def test_a_point_on_the_optical_axis_projects_to_the_principal_point():
    K = CameraIntrinsics.from_fovy(fovy_deg=45, width_px=640, height_px=480)
    T = np.eye(4)
    T[:3, 3] = [0.1, -0.2, 1.5]
    uv, z = project_points(np.array([[0.1, -0.2, 2.5]]), K, CameraExtrinsics(T))
    np.testing.assert_allclose(uv[0], [K.cx_px, K.cy_px], atol=1e-9)
    np.testing.assert_allclose(z, [1.0])


def test_projection_then_deprojection_returns_the_world_point():
    rng = np.random.default_rng(0)
    K = CameraIntrinsics.from_fovy(fovy_deg=60, width_px=320, height_px=240)
    a = rng.normal(size=3)
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    T = np.eye(4)
    T[:3, :3] = R * np.sign(np.linalg.det(R))
    T[:3, 3] = a
    ext = CameraExtrinsics(T)
    p_cam = np.c_[rng.uniform(-0.3, 0.3, (50, 2)), rng.uniform(0.5, 2.0, 50)]
    p_world = p_cam @ T[:3, :3].T + T[:3, 3]
    uv, z = project_points(p_world, K, ext)
    np.testing.assert_allclose(deproject_pixels(uv, z, K, ext), p_world, atol=1e-9)


def test_vertical_field_of_view_sets_the_focal_length():
    K = CameraIntrinsics.from_fovy(fovy_deg=90, width_px=200, height_px=100)
    assert abs(K.fy_px - 50.0) < 1e-9 and K.fx_px == K.fy_px
    assert K.K.shape == (3, 3)
