"""The 3D adapter: the MJCF's visual geoms as Rerun primitives, body poses as ``Transform3D``.

``geom_archetypes`` turns each visual geom into a Rerun primitive in its body's frame; ``body_paths``
names the body hierarchy's entities; :class:`Kinematics` turns recorded joint angles ``q`` (rad) into each
body's pose relative to its parent (``mj_kinematics``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np
import rerun as rr


GHOST_RGBA = (90, 220, 120, 70)  # translucent green
GHOST_INFLATE = 0.03  # the ghost is drawn 3 % larger: no z-fighting when tracking is good


def quat_xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    q = np.asarray(q_wxyz, dtype=float)
    return np.concatenate([q[..., 1:4], q[..., :1]], axis=-1)


def _quat_conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of wxyz quaternions, broadcasting over leading axes."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def _quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` (..., 3) by wxyz quaternions ``q`` (..., 4)."""
    qv = np.concatenate([np.zeros(v.shape[:-1] + (1,)), v], axis=-1)
    return _quat_mul(_quat_mul(q, qv), _quat_conj(q))[..., 1:]


def entity_part(name: str) -> str:
    return rr.escape_entity_path_part(name)


def body_paths(model: mujoco.MjModel) -> list[str]:
    """Entity path of every body below ``world``, by body id (``''`` for the world body).

    E.g. ``['', 'pan_link', 'pan_link/tilt_link']`` for the pan-tilt.
    """
    paths = [""]
    for b in range(1, model.nbody):
        name = entity_part(model.body(b).name or f"body{b}")
        parent = paths[model.body_parentid[b]]
        paths.append(f"{parent}/{name}" if parent else name)
    return paths


def _geom_rgba(model: mujoco.MjModel, g: int) -> np.ndarray:
    rgba = np.array(model.geom_rgba[g], dtype=float)
    mat = model.geom_matid[g]
    if mat >= 0 and np.allclose(rgba, [0.5, 0.5, 0.5, 1.0]):  # MuJoCo: material colour unless rgba set
        rgba = np.array(model.mat_rgba[mat], dtype=float)
    return rgba


def geom_archetypes(
    model: mujoco.MjModel, rgba: Sequence[int] | None = None, inflate: float = 0.0
) -> list[tuple[int, str, list[Any]]]:
    """Rerun archetypes for the visual geoms of ``model``.

    Returns ``(body_id, geom_entity_name, [archetype, ...])`` per drawn geom, posed in
    its body's frame (MuJoCo's compiled ``geom_pos``/``geom_quat``). Box, cylinder,
    capsule, sphere, ellipsoid and mesh are drawn; a plane as a thin box; height fields
    and SDFs are skipped. Geoms in group 3 or above (MuJoCo's hidden groups) and fully
    transparent ones are skipped. ``rgba`` (0-255) overrides every colour and
    ``inflate`` (a fraction) enlarges every geom about its centre: the ghost, drawn
    slightly larger so that it does not z-fight with the body it coincides with.
    """
    out: list[tuple[int, str, list[Any]]] = []
    G = mujoco.mjtGeom
    solid = rr.components.FillMode.Solid
    for g in range(model.ngeom):
        color = np.asarray(rgba, dtype=float) / 255.0 if rgba is not None else _geom_rgba(model, g)
        if model.geom_group[g] >= 3 or color[3] <= 0.0:
            continue
        colors = [int(round(c * 255)) for c in color]
        kind = mujoco.mjtGeom(int(model.geom_type[g]))  # an enum: `in` on numpy ints is unreliable
        size = np.array(model.geom_size[g], dtype=float) * (1.0 + inflate)
        pos = np.array(model.geom_pos[g], dtype=float)
        quat = np.array(model.geom_quat[g], dtype=float)
        xyzw = quat_xyzw(quat)
        name = entity_part(model.geom(g).name or f"geom{g}")
        arch: list[Any]
        if kind == G.mjGEOM_BOX:
            arch = [rr.Boxes3D(half_sizes=[size], centers=[pos], quaternions=[xyzw], colors=[colors], fill_mode=solid)]
        elif kind == G.mjGEOM_PLANE:
            half = [size[0] or 1.0, size[1] or 1.0, 1e-4]
            arch = [rr.Boxes3D(half_sizes=[half], centers=[pos], quaternions=[xyzw], colors=[colors], fill_mode=solid)]
        elif kind == G.mjGEOM_CYLINDER:
            arch = [
                rr.Cylinders3D(
                    lengths=[2 * size[1]], radii=[size[0]], centers=[pos], quaternions=[xyzw], colors=[colors],
                    fill_mode=solid,
                )
            ]
        elif kind == G.mjGEOM_CAPSULE:
            # MuJoCo: centred on pos along local z; Rerun: starts at the translation along +z.
            start = pos + _quat_rotate(quat, np.array([0.0, 0.0, -size[1]]))
            arch = [
                rr.Capsules3D(
                    lengths=[2 * size[1]], radii=[size[0]], translations=[start], quaternions=[xyzw],
                    colors=[colors], fill_mode=solid,
                )
            ]
        elif kind in (G.mjGEOM_SPHERE, G.mjGEOM_ELLIPSOID):
            half = [size[0]] * 3 if kind == G.mjGEOM_SPHERE else size
            arch = [rr.Ellipsoids3D(half_sizes=[half], centers=[pos], quaternions=[xyzw], colors=[colors], fill_mode=solid)]
        elif kind == G.mjGEOM_MESH and model.geom_dataid[g] >= 0:
            m = model.geom_dataid[g]
            v0, nv = model.mesh_vertadr[m], model.mesh_vertnum[m]
            f0, nf = model.mesh_faceadr[m], model.mesh_facenum[m]
            arch = [
                rr.Mesh3D(
                    vertex_positions=model.mesh_vert[v0 : v0 + nv] * (1.0 + inflate),
                    triangle_indices=model.mesh_face[f0 : f0 + nf],
                    albedo_factor=colors,
                ),
                rr.InstancePoses3D(translations=[pos], quaternions=[xyzw]),
            ]
        else:
            continue
        out.append((int(model.geom_bodyid[g]), name, arch))
    return out


def model_joints(model: mujoco.MjModel) -> tuple[list[int], list[str]]:
    """Ids and names of the model's 1-dof (hinge, slide) joints: the record's columns, in order.

    A compliant drive's rotor hinge (``<joint>_motor``, pantilt_mj.plant.model) is not a record column: the
    record holds the link angles, and the rotor body has nothing to draw.
    """
    from ...plant.model import MOTOR_SUFFIX

    kinds = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    names = [model.joint(j).name for j in range(model.njnt)]
    ids = [j for j in range(model.njnt) if int(model.jnt_type[j]) in kinds
           and not (names[j].endswith(MOTOR_SUFFIX) and names[j][: -len(MOTOR_SUFFIX)] in names)]
    return ids, [entity_part(model.joint(j).name or f"joint{j}") for j in ids]


class Kinematics:
    """Body poses relative to their parents, from joint angles, on a private MjData."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        ids, self.joint_names = model_joints(model)
        self.qposadr = np.array([model.jnt_qposadr[j] for j in ids], dtype=int)
        self.parent = np.array(model.body_parentid)

    def relative_poses(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Translations (k, nbody, 3) [m] and wxyz quaternions (k, nbody, 4) of each body in its parent frame."""
        m, d = self.model, self.data
        k = len(q)
        xpos = np.empty((k, m.nbody, 3))
        xquat = np.empty((k, m.nbody, 4))
        for i in range(k):
            d.qpos[self.qposadr] = q[i]
            mujoco.mj_kinematics(m, d)
            xpos[i] = d.xpos
            xquat[i] = d.xquat
        pq = xquat[:, self.parent]
        inv = _quat_conj(pq)
        t_rel = _quat_rotate(inv, xpos - xpos[:, self.parent])
        q_rel = _quat_mul(inv, xquat)
        return t_rel, q_rel
