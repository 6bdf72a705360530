import numpy as np

from rope_planning.geometry import CollisionWorld, Obstacle, occupancy_grid, scene_sdf
from rope_planning.geometry.meshes import obstacle_mesh


def test_sdf_matches_fcl_and_mesh():
    obstacles = [Obstacle("box", [0, 0, 0.1], [0.1, 0.05, 0.1], yaw=0.4),
                 Obstacle("cylinder", [0.5, 0, 0.2], [0.05, 0.2]),
                 Obstacle("hook", [1.0, 0, 0.5], [0.1, 0.5, 0.012], yaw=1.0)]
    rng = np.random.default_rng(0)
    pts = rng.uniform([-0.3, -0.3, 0], [1.3, 0.3, 1.0], (200, 3))
    sdf = scene_sdf(pts, obstacles, max_distance=10)
    world = CollisionWorld(obstacles)
    outside = sdf > 0.01
    np.testing.assert_allclose(world.distances(pts[outside]), sdf[outside], atol=2e-3)
    assert np.array_equal(world.spheres_in_collision(pts, 0.0)[sdf < -0.005], np.ones((sdf < -0.005).sum(), bool))
    for obstacle in obstacles:  # mesh vertices lie on the analytic surface
        mesh = obstacle_mesh(obstacle)
        np.testing.assert_allclose(scene_sdf(mesh.vertices, [obstacle]), 0.0, atol=1e-6)
    assert np.isclose(obstacle_mesh(obstacles[0]).volume, np.prod(2 * np.array(obstacles[0].size)))


def test_occupancy_grid_counts_box_cells():
    box = Obstacle("box", [0, 0, 0], [0.05, 0.05, 0.05])
    occ = occupancy_grid(np.zeros(3), [box], (20, 20, 20), 0.01)
    assert occ.sum() == 10 * 10 * 10


def test_segment_collision():
    world = CollisionWorld([Obstacle("cylinder", [0, 0, 0.1], [0.02, 0.1])])
    assert world.segment_in_collision(np.array([-0.2, 0, 0.05]), np.array([0.2, 0, 0.05]), 0.01)
    assert not world.segment_in_collision(np.array([-0.2, 0.1, 0.05]), np.array([0.2, 0.1, 0.05]), 0.01)
