"""Structure and parameters of a :class:`ServoSystem`: what compiled code fixes, what it reads at run time.

The casadi twin (:mod:`crane_sim.model.symbolic`) and the C code generated from it depend on a
system through two things only:

- its **structure**, fixed in the code: the joints (kind, axis, parent, placement), the output
  point (its joint and offset), the coordinate partitioning (4.2), which input drives which joint
  (the zero pattern of B, eq. 2.9) and which inertial entries are zero;
- its **parameters** π, read at run time: every non-zero inertial entry of every body (mass m,
  centre of mass c, rotational inertia I about c), the armature (rotor inertia, e.g. J_w / r_w²),
  gravity, all damping coefficients d, and the non-zero entries of B (e.g. 1 / r_w).

So cranes that differ in masses, inertias, winch data or damping share one compiled library, and a
study that samples them compiles nothing. Nothing here imports casadi: the structure key is known
before any symbolic expression is built, so a cached library is found without building the twin.
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from crane_sim.errors import CraneSimError
from crane_sim.model.system import ServoSystem, per_system

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def joint_kind_and_axis(joint: pin.JointModel) -> tuple[str, np.ndarray]:
    """('revolute' | 'prismatic', unit axis in the joint frame) of a one-coordinate joint."""
    name = joint.shortname()
    if name in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
        axis = np.asarray(joint.extract().axis, dtype=float)
        return ("revolute" if "Revolute" in name else "prismatic"), axis / np.linalg.norm(axis)
    if name[:-1] in ("JointModelR", "JointModelP") and name[-1] in _AXES:
        return ("revolute" if name[-2] == "R" else "prismatic"), np.array(_AXES[name[-1]])
    raise CraneSimError(f"joint type {name} is not supported by the casadi twin")


_LEVER_AXES = ("x", "y", "z")
_INERTIA_ENTRIES = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
"""The upper triangle of the rotational inertia I (symmetric), row-major."""
_SOURCES = ("structure.py", "symbolic.py")
"""Modules whose code shapes the twin's expressions (so a change to them is a new structure)."""


def _named_values(system: ServoSystem) -> list[tuple[str, float, bool]]:
    """(name, value, always a parameter) of every datum that may enter π, in π's order."""
    model = system.model
    out: list[tuple[str, float, bool]] = []
    for i in range(1, model.njoints):
        inertia = model.inertias[i]
        out.append((f"body{i}.mass", float(inertia.mass), False))
        out += [(f"body{i}.com_{a}", float(inertia.lever[k]), False) for k, a in enumerate("xyz")]
        rotational = inertia.inertia
        out += [(f"body{i}.I{r}{c}", float(rotational[r, c]), False) for r, c in _INERTIA_ENTRIES]
    out += [(f"armature{k}", float(x), False) for k, x in enumerate(model.armature)]
    out += [
        (f"gravity_{a}", float(x), False) for a, x in zip("xyz", model.gravity.linear, strict=True)
    ]
    out += [(f"damping{k}", float(x), True) for k, x in enumerate(system.damping)]
    n_u, nv = system.actuation.shape
    out += [
        (f"B{r}{c}", float(system.actuation[r, c]), False) for r in range(n_u) for c in range(nv)
    ]
    return out


@dataclass(frozen=True)
class ModelStructure:
    """The structure of a system (see the module docstring) and the names of its parameters π.

    Attributes:
        key: hex digest identifying the structure (and the code that turns it into expressions).
        parameter_names: the entries of π, in order, e.g. ``body5.mass`` or ``damping2``.
    """

    key: str
    parameter_names: tuple[str, ...]

    def index(self, name: str) -> int | None:
        """Position of ``name`` in π, or None when that datum is a structural zero."""
        try:
            return self.parameter_names.index(name)
        except ValueError:
            return None


@per_system
def parameter_values(system: ServoSystem) -> np.ndarray:
    """π of ``system``: its non-zero (or always-runtime) data in the order of its structure.

    Memoised per system (read-only: every user shares it).
    """
    values = np.array(
        [value for _, value, always in _named_values(system) if always or value != 0.0]
    )
    values.flags.writeable = False
    return values


def _geometry(system: ServoSystem) -> bytes:
    """Everything fixed in the generated code except the zero pattern, as bytes."""
    model = system.model
    chunks: list[bytes] = [f"nv={model.nv};nq={model.nq};nu={system.actuation.shape[0]}".encode()]
    for i in range(1, model.njoints):
        joint = model.joints[i]
        placement = model.jointPlacements[i]
        chunks.append(
            f"{joint.shortname()};{model.parents[i]};{joint.idx_q};{joint.idx_v}".encode()
        )
        if "Unaligned" in joint.shortname():
            chunks.append(np.asarray(joint.extract().axis, dtype=float).tobytes())
        chunks += [
            np.asarray(placement.rotation).tobytes(),
            np.asarray(placement.translation).tobytes(),
        ]
    frame = model.frames[system.output_frame_id]
    chunks.append(f"output={frame.parentJoint}".encode())
    chunks.append(np.asarray(frame.placement.translation).tobytes())
    chunks.append(f"independent={system.independent}".encode())
    return b"\0".join(chunks)


@functools.cache
def _code_digest() -> bytes:
    here = Path(__file__).resolve().parent
    return b"".join(hashlib.sha256((here / name).read_bytes()).digest() for name in _SOURCES)


@per_system
def model_structure(system: ServoSystem) -> ModelStructure:
    """The structure of ``system`` and its parameter names (cheap: no symbolic expression built).

    Memoised per system: a system's model must not change once it has been used.
    """
    names = tuple(name for name, value, always in _named_values(system) if always or value != 0.0)
    digest = hashlib.sha256()
    digest.update(_geometry(system))
    digest.update("\0".join(names).encode())
    digest.update(_code_digest())
    return ModelStructure(key=digest.hexdigest()[:24], parameter_names=names)
