"""Pinpointed muscle force control: the assist torque that makes chosen muscles carry chosen forces (DESIGN §3.3).

The user's entry points are :func:`plan` (re-exported as :func:`pmfc.plan`) and
:func:`~pmfc.planning.sweeping.sweep` (:func:`pmfc.sweep`); what they return is in
:mod:`~pmfc.planning.results`. The package's layers, each a module:

========================  ==============================================================
``targets``               targets: ratios, :class:`~pmfc.Force`, :class:`~pmfc.Activation`
``inputs``                the other inputs checked: non-target objective, hand force
``results``               :class:`Plan`, :class:`TargetResult`, :class:`Verification`
``task``                  one task's data, built once (:class:`~pmfc.planning.task.TaskSetup`)
``engine``                the search: node QPs, pattern branch and bound, local moves
``feasibility``           the bounded-device verdict by a branch and bound over torques
``planner``               :func:`plan`: frames, one frame's search, the plan packaged
``sweeping``              :func:`~pmfc.planning.sweeping.sweep` over grids of targets and postures
========================  ==============================================================

Backends are called only through :mod:`pmfc.solvers`. The method, its proofs and its
certificates are described in ``docs/planning.md``.
"""

from __future__ import annotations

from . import feasibility, sweeping, targets
from .engine import FREE, OPEN, SATURATED, ZERO
from .inputs import NONTARGET_OBJECTIVES, HandForceBounds
from .planner import plan
from .results import Plan, PlanCertificate, TargetResult, Verification

__all__ = ["Plan", "PlanCertificate", "TargetResult", "Verification", "HandForceBounds", "plan", "NONTARGET_OBJECTIVES",
           "feasibility", "sweeping", "targets", "ZERO", "FREE", "SATURATED", "SAT", "OPEN"]

#: The name ``pmfc.planning`` (and ``pmfc.feasibility``) gave ``SATURATED`` before the states had one home.
SAT = SATURATED
