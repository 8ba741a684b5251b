"""MANO forward kinematics in numpy (:class:`ManoLayer`), in metres and the library's keypoint order."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from unidex_core.errors import InputError
from unidex_core.geometry import rotation_from_axis_angle
from unidex_core.sources.keypoints import reorder_keypoints
from unidex_core.sources.mano.model import ManoModel, load_mano_model

__all__ = ["MANO_TO_UNIFIED", "TIP_VERTICES", "ManoOutput", "ManoLayer", "mano_layer", "mano_frames",
           "axis_angle_to_matrix"]

#: MANO native joints (0 wrist, 1-3 index, 4-6 middle, 7-9 little, 10-12 ring, 13-15 thumb) followed by
#: the tips (16 thumb, 17 index, 18 middle, 19 ring, 20 little) -> the library's 21-keypoint order.
MANO_TO_UNIFIED = (0, 13, 14, 15, 16, 1, 2, 3, 17, 4, 5, 6, 18, 10, 11, 12, 19, 7, 8, 9, 20)

#: Fingertip vertex ids (thumb, index, middle, ring, little) per side.
TIP_VERTICES = {"right": (745, 317, 444, 556, 673), "left": (745, 317, 445, 556, 673)}


axis_angle_to_matrix = rotation_from_axis_angle
"""Rodrigues ``(..., 3)`` axis-angle (radians) -> ``(..., 3, 3)``: :func:`unidex_core.geometry.rotation_from_axis_angle`
(the name MANO code knows it by)."""


@dataclass(frozen=True)
class ManoOutput:
    """What :class:`ManoLayer` returns (metres, float64; ``B`` = the input's batch shape).

    Attributes:
        keypoints: ``(*B, 21, 3)`` in the library order (wrist, thumb 1-4, index ... little 17-20).
        joints: ``(*B, 16, 3)`` MANO native joints.
        T_params_wrist: ``(*B, 4, 4)`` wrist frame (rotation = global orient, origin = wrist joint).
        vertices: ``(*B, 778, 3)`` or None unless ``return_vertices``.
    """

    keypoints: np.ndarray
    joints: np.ndarray
    T_params_wrist: np.ndarray
    vertices: np.ndarray | None = None


class ManoLayer:
    """MANO forward kinematics with manopth-compatible settings, in metres.

    Args:
        model: the loaded pickle (:func:`load_mano_model`).
        use_pca: finger pose given as ``ncomps`` PCA coefficients instead of 45 axis-angle values.
        ncomps: number of PCA components (``use_pca`` only).
        flat_hand_mean: True (manopth default; HOI4D, TACO, H2O): a zero pose is the flat hand.
            False (smplx default; HOT3D): ``hands_mean`` is added to the finger pose.
        center_idx: if set, the keypoints/vertices are shifted so that native joint ``center_idx``
            sits at the origin before ``trans`` is added (TACO: 0, so the wrist is at ``trans``).
        fix_left_shapedirs: flip the sign of ``shapedirs[:, 0]`` on the left model (the known MANO
            v1.2 left-hand bug that smplx-based pipelines such as HOT3D's correct).
    """

    def __init__(self, model: ManoModel, *, use_pca: bool = False, ncomps: int = 45, flat_hand_mean: bool = True,
                 center_idx: int | None = None, fix_left_shapedirs: bool = False):
        if use_pca and not 1 <= ncomps <= model.hands_components.shape[0]:
            raise InputError(f"ncomps={ncomps} is not valid; valid: 1..{model.hands_components.shape[0]}")
        if center_idx is not None and not 0 <= center_idx < 16:
            raise InputError(f"center_idx={center_idx} is not valid; valid: None or 0..15 (MANO native joints)")
        self.model, self.side = model, model.side
        self.use_pca, self.ncomps = use_pca, (ncomps if use_pca else 45)
        self.flat_hand_mean, self.center_idx = flat_hand_mean, center_idx
        shapedirs = model.shapedirs
        if fix_left_shapedirs and model.side == "left":
            shapedirs = shapedirs.copy()
            shapedirs[:, 0, :] *= -1.0
        self._shapedirs = shapedirs
        self._tips = np.asarray(TIP_VERTICES[model.side])
        # joints depend on the shape only: J = J_regressor @ (v_template + shapedirs @ betas)
        self._J_template = model.J_regressor @ model.v_template  # (16, 3)
        self._J_shapedirs = np.einsum("jv,vcb->jcb", model.J_regressor, shapedirs)  # (16, 3, n_betas)

    @property
    def n_pose(self) -> int:
        """Finger-pose length expected after the 3 global-orient values (45, or ``ncomps``)."""
        return self.ncomps

    def finger_pose(self, coeffs) -> np.ndarray:
        """``(*B, n_pose)`` -> ``(*B, 45)`` axis-angle finger pose (PCA expansion and mean added)."""
        c = np.asarray(coeffs, dtype=np.float64)
        full = c @ self.model.hands_components[: self.ncomps] if self.use_pca else c
        return full if self.flat_hand_mean else full + self.model.hands_mean

    def __call__(self, pose, betas=None, trans=None, *, global_orient=None,
                 return_vertices: bool = False) -> ManoOutput:
        """Evaluate the hand.

        Args:
            pose: ``(*B, 3 + n_pose)`` global orient followed by the finger pose (manopth layout), or
                ``(*B, n_pose)`` when ``global_orient`` is given separately.
            betas: ``(*B, n_betas)`` or ``(n_betas,)`` shape; zeros if None.
            trans: ``(*B, 3)`` translation in metres; zeros if None.
            global_orient: ``(*B, 3)`` axis-angle of the wrist.
            return_vertices: also skin all 778 vertices (otherwise only the five tip vertices).
        """
        pose = np.asarray(pose, dtype=np.float64)
        if global_orient is not None:
            go = np.asarray(global_orient, dtype=np.float64)
            pose = np.concatenate([np.broadcast_to(go, pose.shape[:-1] + (3,)), pose], axis=-1)
        if pose.shape[-1:] != (3 + self.n_pose,):
            mode = f"PCA with ncomps={self.ncomps}" if self.use_pca else "full axis-angle"
            raise InputError(f"MANO pose has {pose.shape[-1]} values per hand; {mode} expects 3 + {self.n_pose}")
        batch = pose.shape[:-1]
        P = pose.reshape(-1, pose.shape[-1])
        n = P.shape[0]
        m = self.model
        nb = self._shapedirs.shape[-1]
        b = np.zeros((n, nb)) if betas is None else np.broadcast_to(
            np.asarray(betas, dtype=np.float64)[..., :nb], batch + (nb,)).reshape(n, nb)
        t = np.zeros((n, 3)) if trans is None else np.broadcast_to(
            np.asarray(trans, dtype=np.float64), batch + (3,)).reshape(n, 3)

        full = np.concatenate([P[:, :3], self.finger_pose(P[:, 3:])], axis=1)  # (n, 48)
        R = rotation_from_axis_angle(full.reshape(n, 16, 3))  # (n, 16, 3, 3)

        J = self._J_template + np.einsum("jcb,nb->njc", self._J_shapedirs, b)  # (n, 16, 3)
        G = np.zeros((n, 16, 4, 4))
        G[..., 3, 3] = 1.0
        G[:, 0, :3, :3], G[:, 0, :3, 3] = R[:, 0], J[:, 0]
        for i in range(1, 16):
            par = m.parents[i]
            G[:, i, :3, :3] = G[:, par, :3, :3] @ R[:, i]
            G[:, i, :3, 3] = np.einsum("nij,nj->ni", G[:, par, :3, :3], J[:, i] - J[:, par]) + G[:, par, :3, 3]
        joints = G[:, :, :3, 3].copy()

        vids = np.arange(778) if return_vertices else self._tips
        verts = self._skin(vids, R, J, G, b)  # (n, len(vids), 3)
        tips = verts[:, self._tips] if return_vertices else verts
        kp = reorder_keypoints(np.concatenate([joints, tips], axis=1), MANO_TO_UNIFIED)

        shift = t[:, None, :]
        if self.center_idx is not None:
            shift = shift - joints[:, self.center_idx][:, None, :]
        kp, joints = kp + shift, joints + shift
        if return_vertices:
            verts = verts + shift
        T = np.zeros((n, 4, 4))
        T[:, :3, :3], T[:, :3, 3], T[:, 3, 3] = R[:, 0], joints[:, 0], 1.0
        return ManoOutput(
            keypoints=kp.reshape(batch + (21, 3)),
            joints=joints.reshape(batch + (16, 3)),
            T_params_wrist=T.reshape(batch + (4, 4)),
            vertices=verts.reshape(batch + (778, 3)) if return_vertices else None,
        )

    def _skin(self, vids: np.ndarray, R: np.ndarray, J: np.ndarray, G: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Linear blend skinning of vertices ``vids``: ``(n, len(vids), 3)`` before any shift."""
        m = self.model
        n = R.shape[0]
        v_shaped = m.v_template[vids] + np.einsum("vcb,nb->nvc", self._shapedirs[vids], b)
        pose_feat = (R[:, 1:] - np.eye(3)).reshape(n, 135)
        v_posed = v_shaped + np.einsum("vcp,np->nvc", m.posedirs[vids], pose_feat)
        # A_i = G_i @ [I, -J_i]: moves rest-pose points with joint i's transform
        A = G.copy()
        A[:, :, :3, 3] -= np.einsum("nkij,nkj->nki", G[:, :, :3, :3], J)
        Tv = np.einsum("vk,nkij->nvij", m.weights[vids], A)
        return np.einsum("nvij,nvj->nvi", Tv[..., :3, :3], v_posed) + Tv[..., :3, 3]


def mano_layer(side: str, mano_dir: str | os.PathLike | None = None, **settings: Any) -> ManoLayer:
    """:class:`ManoLayer` for ``side`` from the MANO folder (``--mano-dir`` / ``$UNIDEX_MANO_DIR``)."""
    return ManoLayer(load_mano_model(side, mano_dir), **settings)


def mano_frames(side: str, mano_dir: str | os.PathLike | None, settings: dict[str, Any],
                params: Sequence[tuple[Any, Any, Any] | None]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One hand over ``n`` frames through the MANO layer, in one batched call over the frames that have parameters.

    Args:
        side: ``"left"`` or ``"right"``.
        mano_dir: the MANO folder (see :func:`mano_layer`); read only when some frame has parameters.
        settings: the dataset's layer settings (:class:`ManoLayer` keywords).
        params: per frame ``(pose (48,), betas (10,), trans (3,))``, or ``None`` where the hand is absent.

    Returns:
        ``keypoints (n, 21, 3)``, ``T_params_wrist (n, 4, 4)`` (in the parameters' frame; NaN where absent) and
        ``valid (n,)`` bool.
    """
    n = len(params)
    kp, T = np.full((n, 21, 3), np.nan), np.full((n, 4, 4), np.nan)
    valid = np.array([p is not None for p in params], dtype=bool)
    present = [p for p in params if p is not None]
    if present:
        pose, betas, trans = (np.stack([np.asarray(p[k], dtype=np.float64) for p in present]) for k in range(3))
        out = mano_layer(side, mano_dir, **settings)(pose, betas=betas, trans=trans)
        kp[valid], T[valid] = out.keypoints, out.T_params_wrist
    return kp, T, valid
