"""Batched kinematics of one side of one hand on torch.

Two evaluators share one URDF:

* :meth:`HandModel.link_poses` goes through ``pytorch_kinematics`` (any link, differentiable, any
  device) with the mimic map applied first, since ``pytorch_kinematics`` ignores ``<mimic>``;
* :meth:`HandModel.tips_and_jacobian` is a compiled fingertip kernel: fixed joints folded into
  constants, the tree evaluated level by level for the whole batch, and the positional Jacobian in
  closed form (``axis x (p_tip - p_joint)``). It is what the retargeting solver calls every
  iteration; an autograd Jacobian through the generic chain would be several times slower.

All joint vectors are in the URDF's actuated-joint order (mimic joints included) unless a name says
``ind`` (independent joints only). Positions are in the hand's base (root) link frame, metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from unidex_core._optional import require
from unidex_core.geometry import transform_from_xyz_rpy
from unidex_core.kinematics.mimic import MimicMap
from unidex_core.urdf_info import UrdfInfo

__all__ = ["HandModel", "load_hand_model"]


@dataclass(frozen=True)
class _Kernel:
    """Constant arrays of the fingertip kernel (numpy; moved to torch per dtype/device)."""

    parent: np.ndarray  # (n,) frame index of each movable joint's parent frame (0 = root, 1+k = joint k)
    C: np.ndarray  # (n, 4, 4) parent frame -> joint frame (before the joint's motion)
    axis: np.ndarray  # (n, 3) joint axis in the joint frame (unit)
    prismatic: np.ndarray  # (n,) bool
    levels: tuple[np.ndarray, ...]  # joints grouped by depth
    tip_parent: np.ndarray  # (m,)
    tip_C: np.ndarray  # (m, 4, 4)
    ancestor: np.ndarray  # (m, n) bool: joint j moves tip i


def _build_kernel(info: UrdfInfo, tips: tuple[str, ...]) -> _Kernel:
    act = list(info.actuated_joints)
    jidx = {n: k for k, n in enumerate(act)}
    by_child = {j.child: j for j in info.joints}

    def frame_of_link(link: str) -> tuple[int, np.ndarray]:
        """(frame index, constant T_frame_link) folding fixed joints up to the nearest movable joint."""
        T = np.eye(4)
        while link != info.root_link:
            j = by_child[link]
            T = transform_from_xyz_rpy(j.xyz, j.rpy) @ T
            if j.movable:
                # T currently = origin @ (fixed chain below); the motion sits between origin and the rest
                return 1 + jidx[j.name], np.linalg.inv(transform_from_xyz_rpy(j.xyz, j.rpy)) @ T
            link = j.parent
        return 0, T

    n = len(act)
    parent = np.zeros(n, dtype=np.int64)
    C = np.zeros((n, 4, 4))
    axis = np.zeros((n, 3))
    prismatic = np.zeros(n, dtype=bool)
    depth = np.zeros(n, dtype=np.int64)
    for k, name in enumerate(act):
        j = info.joint(name)
        f, T_f_parentlink = frame_of_link(j.parent)
        parent[k] = f
        C[k] = T_f_parentlink @ transform_from_xyz_rpy(j.xyz, j.rpy)
        a = np.asarray(j.axis, float)
        axis[k] = a / np.linalg.norm(a)
        prismatic[k] = j.type == "prismatic"
    for k in range(n):  # depth = number of movable ancestors
        d, f = 0, parent[k]
        while f != 0:
            d, f = d + 1, parent[f - 1]
        depth[k] = d
    levels = tuple(np.flatnonzero(depth == d) for d in range(int(depth.max(initial=-1)) + 1))
    m = len(tips)
    tip_parent = np.zeros(m, dtype=np.int64)
    tip_C = np.zeros((m, 4, 4))
    ancestor = np.zeros((m, n), dtype=bool)
    for i, tip in enumerate(tips):
        f, T = frame_of_link(tip)
        tip_parent[i], tip_C[i] = f, T
        while f != 0:
            ancestor[i, f - 1] = True
            f = parent[f - 1]
    return _Kernel(parent, C, axis, prismatic, levels, tip_parent, tip_C, ancestor)


class HandModel:
    """Kinematics of one hand side.

    Attributes:
        joint_names: actuated joints ``(n,)`` (URDF order); ``mimic``: the :class:`MimicMap`.
        tip_links: fingertip links ``(m,)`` in finger order (thumb -> little).
        lower, upper: actuated-joint limits ``(n,)``; ``lower_ind, upper_ind``: independent-joint
            limits ``(k,)`` tightened so every mimic joint stays inside its own limits.
    """

    def __init__(self, info: UrdfInfo, tip_links: tuple[str, ...], urdf_text: str | None = None, name: str = ""):
        self.name = name
        self.info = info
        self.joint_names = info.actuated_joints
        self.tip_links = tuple(tip_links)
        self.mimic = MimicMap.from_urdf_info(info)
        lim = info.limits()
        self.lower = np.array([lim[n][0] for n in self.joint_names])
        self.upper = np.array([lim[n][1] for n in self.joint_names])
        self.lower_ind, self.upper_ind = self.mimic.independent_limits(info)
        self._kernel = _build_kernel(info, self.tip_links)
        self._urdf_text = urdf_text
        self._torch_consts: dict = {}
        self._chain = None

    # -- sizes -----------------------------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def n_independent(self) -> int:
        return len(self.mimic.independent)

    @property
    def n_tips(self) -> int:
        return len(self.tip_links)

    @property
    def finger_chains(self):
        """The per-finger chain layout (:class:`~unidex_core.kinematics.chains.FingerChains`), built once."""
        if getattr(self, "_finger_chains", None) is None:
            from unidex_core.kinematics.chains import FingerChains

            self._finger_chains = FingerChains(self)
        return self._finger_chains

    # -- mimic on torch --------------------------------------------------------------------------
    def _consts(self, dtype, device):
        key = (dtype, device)
        if key not in self._torch_consts:
            torch = require("torch")
            k = self._kernel
            t = lambda a: torch.as_tensor(a, dtype=dtype, device=device)  # noqa: E731
            K = np.zeros((len(k.axis), 3, 3))
            ax = k.axis
            K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -ax[:, 2], ax[:, 1], -ax[:, 0]
            K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = ax[:, 2], -ax[:, 1], ax[:, 0]
            self._torch_consts[key] = {
                "A": t(self.mimic.A), "b": t(self.mimic.b),
                "C_R": t(k.C[:, :3, :3]), "C_p": t(k.C[:, :3, 3]), "axis": t(k.axis),
                "K": t(K), "K2": t(K @ K), "prismatic": torch.as_tensor(k.prismatic, device=device),
                "tip_R": t(k.tip_C[:, :3, :3]), "tip_p": t(k.tip_C[:, :3, 3]),
                "pair_tip": torch.as_tensor(np.nonzero(k.ancestor)[0], device=device),
                "pair_joint": torch.as_tensor(np.nonzero(k.ancestor)[1], device=device),
                "levels": [torch.as_tensor(lv, device=device) for lv in k.levels],
                "parent": torch.as_tensor(k.parent, device=device),
                "tip_parent": torch.as_tensor(k.tip_parent, device=device),
            }
        return self._torch_consts[key]

    def expand(self, q_ind):
        """``(..., k)`` independent -> ``(..., n)`` actuated joints (torch), mimic exact."""
        c = self._consts(q_ind.dtype, q_ind.device)
        return q_ind @ c["A"].T + c["b"]

    def reduce(self, q):
        """``(..., n)`` actuated -> ``(..., k)`` independent joints (torch)."""
        return q[..., self.mimic.independent_index.tolist()]

    # -- the fingertip kernel --------------------------------------------------------------------
    def tips_and_jacobian(self, q, jacobian: bool = True):
        """Fingertip positions and their Jacobian w.r.t. the actuated joints.

        Args:
            q: ``(B, n)`` actuated joint values (torch).
        Returns:
            ``p_tips`` ``(B, m, 3)`` in the base frame and ``J`` ``(B, m, 3, n)`` (or ``None``).
        """
        torch = require("torch")
        c = self._consts(q.dtype, q.device)
        B, n = q.shape
        R = q.new_zeros((B, n + 1, 3, 3))
        p = q.new_zeros((B, n + 1, 3))
        R[:, 0] = torch.eye(3, dtype=q.dtype, device=q.device)
        jpos = q.new_zeros((B, n, 3))
        jaxis = q.new_zeros((B, n, 3))
        for lv in c["levels"]:
            par = c["parent"][lv]
            R_par, p_par = R[:, par], p[:, par]  # (B, L, 3, 3), (B, L, 3)
            R_j = R_par @ c["C_R"][lv]
            p_j = p_par + (R_par @ c["C_p"][lv].unsqueeze(-1)).squeeze(-1)
            ql = q[:, lv]
            ax_w = (R_j @ c["axis"][lv].unsqueeze(-1)).squeeze(-1)
            s, co = torch.sin(ql)[..., None, None], torch.cos(ql)[..., None, None]
            pris = c["prismatic"][lv]
            rot = torch.eye(3, dtype=q.dtype, device=q.device) + s * c["K"][lv] + (1 - co) * c["K2"][lv]
            if bool(pris.any()):
                rot = torch.where(pris[None, :, None, None], torch.eye(3, dtype=q.dtype, device=q.device), rot)
                p_j = p_j + torch.where(pris[None, :, None], ax_w * ql[..., None], torch.zeros_like(p_j))
            R[:, lv + 1] = R_j @ rot
            p[:, lv + 1] = p_j
            jpos[:, lv], jaxis[:, lv] = p_j, ax_w
        tp = c["tip_parent"]
        tips = p[:, tp] + (R[:, tp] @ c["tip_p"].unsqueeze(-1)).squeeze(-1)  # (B, m, 3)
        if not jacobian:
            return tips, None
        # only (tip, joint) pairs where the joint moves the tip: d p_tip / d q_j = a_j x (p_tip - p_j)
        ti, ji = c["pair_tip"], c["pair_joint"]
        ax = jaxis[:, ji]  # (B, P, 3)
        lin = torch.linalg.cross(ax, tips[:, ti] - jpos[:, ji], dim=-1)
        pris = c["prismatic"][ji]
        if bool(pris.any()):
            lin = torch.where(pris[None, :, None], ax, lin)
        J = q.new_zeros((B, self.n_tips, self.n_joints, 3))
        J[:, ti, ji] = lin
        return tips, J.transpose(2, 3)  # (B, m, 3, n)

    def fingertips(self, q):
        """``(B, n)`` actuated joints (torch or numpy) -> ``(B, m, 3)`` fingertip positions (torch)."""
        torch = require("torch")
        if not isinstance(q, torch.Tensor):
            q = torch.as_tensor(np.asarray(q), dtype=torch.float64)
        return self.tips_and_jacobian(q, jacobian=False)[0]

    # -- generic differentiable FK through pytorch-kinematics ------------------------------------
    @property
    def chain(self):
        """The ``pytorch_kinematics`` chain (built on first use)."""
        if self._chain is None:
            pk = require("pytorch_kinematics")
            text = self._urdf_text if self._urdf_text is not None else open(self.info.path, encoding="utf-8").read()
            self._chain = pk.build_chain_from_urdf(text.encode("utf-8"))
            self._chain_order = [self.joint_names.index(n) for n in self._chain.get_joint_parameter_names()]
        return self._chain

    def link_poses(self, q, links=None):
        """``T_base_link`` ``(B, 4, 4)`` for ``links`` (default: all) from actuated joints ``q`` ``(B, n)``.

        Differentiable; runs on ``q``'s device and dtype. Mimic joints must already hold their
        values (use :meth:`expand` from independent joints).
        """
        chain = self.chain
        chain = chain.to(dtype=q.dtype, device=q.device)
        out = chain.forward_kinematics(q[:, self._chain_order], frame_indices=None)
        names = links if links is not None else list(out)
        return {lk: out[lk].get_matrix() for lk in names}


@lru_cache(maxsize=64)
def _cached(spec, side: str) -> HandModel:
    info = spec.urdf_info(side)
    return HandModel(info, spec.side(side).fingertip_links, name=f"{spec.name}/{side}")


def load_hand_model(spec, side: str) -> HandModel:
    """The (cached) :class:`HandModel` of ``spec``'s ``side``."""
    spec.side(side)  # validates the side name
    return _cached(spec, side)
