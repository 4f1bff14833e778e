"""The robot's MuJoCo geometry in a recording (entity ``robot/<body>/<geom>``), posed per sample.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr

from testbed.recording.paths import (
    ROBOT_PATH,
    entity_path,
)
from testbed.robot.elements import keep_mujoco_warnings_in_the_counters
from testbed.run.record import RunRecord

__all__: list[str] = []


def _xyzw(quat_wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo quaternions (w, x, y, z) to Rerun's (x, y, z, w)."""
    return np.asarray(quat_wxyz, dtype=float)[..., [1, 2, 3, 0]]


def _geom_shape(model, g: int, colour: list[int]) -> object | None:
    """The Rerun archetype drawing MuJoCo geom ``g`` in its own frame, or None if unsupported."""
    import mujoco

    gtype = int(model.geom_type[g])
    size = np.asarray(model.geom_size[g], dtype=float)
    solid = rr.components.FillMode.Solid
    kinds = mujoco.mjtGeom
    if gtype == kinds.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(radii=[size[0]], colors=[colour], fill_mode=solid)
    if gtype == kinds.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size[:3]], colors=[colour], fill_mode=solid)
    if gtype == kinds.mjGEOM_CAPSULE:
        # MuJoCo: centred on the geom frame, half-length size[1]; Rerun: from 0 to +length.
        return rr.Capsules3D(
            lengths=[2.0 * size[1]],
            radii=[size[0]],
            translations=[[0.0, 0.0, -size[1]]],
            colors=[colour],
            fill_mode=solid,
        )
    if gtype == kinds.mjGEOM_CYLINDER:
        return rr.Cylinders3D(
            lengths=[2.0 * size[1]], radii=[size[0]], colors=[colour], fill_mode=solid
        )
    if gtype == kinds.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size[:3]], colors=[colour], fill_mode=solid)
    if gtype == kinds.mjGEOM_PLANE and size[0] > 0 and size[1] > 0:
        return rr.Boxes3D(half_sizes=[[size[0], size[1], 0.0]], colors=[colour], fill_mode=solid)
    if gtype == kinds.mjGEOM_MESH:
        mesh = int(model.geom_dataid[g])
        v0, nv = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
        f0, nf = int(model.mesh_faceadr[mesh]), int(model.mesh_facenum[mesh])
        return rr.Mesh3D(
            vertex_positions=model.mesh_vert[v0 : v0 + nv],
            triangle_indices=model.mesh_face[f0 : f0 + nf],
            albedo_factor=colour,
        )
    return None


def _geom_colour(model, g: int) -> list[int]:
    rgba = np.asarray(model.geom_rgba[g], dtype=float)
    mat = int(model.geom_matid[g])
    if mat >= 0:
        rgba = np.asarray(model.mat_rgba[mat], dtype=float)
    return [int(round(255 * float(np.clip(c, 0.0, 1.0)))) for c in rgba]


def _compiled(mjcf_path: Path):
    """The MJCF compiled, MuJoCo's warnings kept out of ``MUJOCO_LOG.TXT``."""
    import mujoco

    keep_mujoco_warnings_in_the_counters()
    return mujoco.MjModel.from_xml_path(str(mjcf_path))


def _log_robot(
    rec: rr.RecordingStream,
    record: RunRecord,
    mjcf_path: Path,
    indexes: list[rr.TimeColumn],
) -> None:
    """Static geometry of every body's geoms and the per-sample body poses.

    Poses come from ``mujoco.mj_kinematics`` at each ``record.qpos[k]``; nothing about
    the model (joint names, number of bodies) is assumed.
    """
    import mujoco

    model = _compiled(mjcf_path)
    data = mujoco.MjData(model)
    qpos = np.asarray(record.qpos, dtype=float)
    if qpos.ndim != 2 or qpos.shape != (record.n_samples, model.nq):
        raise ValueError(
            f"RunRecord.qpos has shape {qpos.shape}, but {mjcf_path} has nq = {model.nq} "
            f"and the record {record.n_samples} samples"
        )

    def name(obj: int, idx: int, fallback: str) -> str:
        return mujoco.mj_id2name(model, obj, idx) or fallback

    body_names = [
        "world" if b == 0 else name(mujoco.mjtObj.mjOBJ_BODY, b, f"body_{b}")
        for b in range(model.nbody)
    ]
    rec.log(ROBOT_PATH, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True, strict=True)

    bodies_with_geoms: set[int] = set()
    for g in range(model.ngeom):
        shape = _geom_shape(model, g, _geom_colour(model, g))
        if shape is None:
            continue
        b = int(model.geom_bodyid[g])
        bodies_with_geoms.add(b)
        gname = name(mujoco.mjtObj.mjOBJ_GEOM, g, f"geom_{g}")
        path = entity_path(ROBOT_PATH, body_names[b], gname)
        rec.log(
            path,
            rr.Transform3D(translation=model.geom_pos[g], quaternion=_xyzw(model.geom_quat[g])),
            shape,
            static=True,
            strict=True,
        )

    moving = sorted(b for b in bodies_with_geoms if b != 0)
    if not moving:
        return
    xpos = np.empty((record.n_samples, model.nbody, 3))
    xquat = np.empty((record.n_samples, model.nbody, 4))
    for k in range(record.n_samples):
        data.qpos[:] = qpos[k]
        mujoco.mj_kinematics(model, data)
        xpos[k] = data.xpos
        xquat[k] = data.xquat
    for b in moving:
        rec.send_columns(
            entity_path(ROBOT_PATH, body_names[b]),
            indexes=indexes,
            columns=rr.Transform3D.columns(translation=xpos[:, b], quaternion=_xyzw(xquat[:, b])),
            strict=True,
        )
