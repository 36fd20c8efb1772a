"""A picture of a robot's SSLs drawn over its collision meshes (matplotlib, 3D)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from safestop.robot.model import RobotModel

_COLORS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442")


def world_meshes(robot: RobotModel, q: np.ndarray, max_faces: int = 1500) -> list[tuple[np.ndarray, np.ndarray]]:
    """(vertices, faces) of every collision mesh of a URDF robot at ``q``, in the world frame."""
    import trimesh

    from safestop.robot.description import _urdf_model, package_dirs, urdf_path
    from safestop.robot.ssl_fit import _base_of, _primitive_points

    loaded = robot.description
    model, _ = _urdf_model(loaded)
    geom = pin.buildGeomFromUrdf(model, str(urdf_path(loaded)), pin.GeometryType.COLLISION,
                                 package_dirs=package_dirs(loaded))
    data = robot.create_data()
    pin.forwardKinematics(robot.pin_model, data, q)
    base = _base_of(robot)
    out = []
    for o in geom.geometryObjects:
        placement = (data.oMi[o.parentJoint] if o.parentJoint != 0 else base) * o.placement
        path = getattr(o, "meshPath", "")
        if path and Path(path).is_file():
            mesh = trimesh.load(path, force="mesh")
            mesh.vertices = np.asarray(mesh.vertices) * np.asarray(o.meshScale)
            if len(mesh.faces) > max_faces:
                try:
                    mesh = mesh.simplify_quadric_decimation(face_count=max_faces)
                except Exception:  # noqa: BLE001 - decimation is optional (fast_simplification)
                    pass
        else:
            pts, _ = _primitive_points(o.geometry)
            mesh = trimesh.convex.convex_hull(pts)
        v = np.asarray(mesh.vertices) @ placement.rotation.T + placement.translation
        out.append((v, np.asarray(mesh.faces)))
    return out


def _capsule(ax, a: np.ndarray, b: np.ndarray, r: float, color: str) -> None:
    axis = b - a
    length = float(np.linalg.norm(axis))
    u = axis / length if length > 1e-12 else np.array([0.0, 0.0, 1.0])
    tmp = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(u, tmp)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    phi = np.linspace(0.0, 2.0 * np.pi, 40)
    theta = np.linspace(-np.pi / 2, np.pi / 2, 20)
    # A capsule as one surface: the lower hemisphere at a, the upper at b.
    rows = []
    for th in theta:
        centre = a if th < 0 else b
        ring = (centre + r * np.sin(th) * u)[None, :] + r * np.cos(th) * (
            np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
        rows.append(ring)
    grid = np.array(rows)
    ax.plot_surface(grid[..., 0], grid[..., 1], grid[..., 2], color=color, alpha=0.16, linewidth=0, shade=False)
    ax.plot(*np.column_stack([a, b]), color=color, lw=2.0)


def draw_robot(ax, robot: RobotModel, meshes_of: RobotModel | None = None, q: np.ndarray | None = None,
               title: str = "") -> None:
    """Draw the collision meshes of ``meshes_of`` (default ``robot``) and ``robot``'s SSLs at ``q``."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from safestop.robot.kinematics import frame_points, ssl_segments

    q = robot.ready if q is None else q
    mesh_robot = meshes_of or robot
    for v, f in world_meshes(mesh_robot, q):
        ax.add_collection3d(Poly3DCollection(v[f], facecolor="0.38", edgecolor="none", alpha=0.85))
    a, b = ssl_segments(robot, frame_points(robot, robot.create_data(), q))
    for k, s in enumerate(robot.ssls):
        _capsule(ax, a[k], b[k], s.radius, _COLORS[k % len(_COLORS)])
    pts = np.vstack([a, b])
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    half = 0.5 * float(np.max(pts.max(axis=0) - pts.min(axis=0))) + 0.2
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=12, azim=-75)
    ax.set_title(title, fontsize=9)
    ax.tick_params(labelsize=6)
    ax.set_xlabel("x [m]", fontsize=7)
    ax.set_ylabel("y [m]", fontsize=7)
    ax.set_zlabel("z [m]", fontsize=7)
