"""MJCF loading with parameter overrides, and reading the true plant back.

This is the MuJoCo adapter of the plant: :mod:`pantilt_mj.plant.dynamics` holds the
analytic model, which knows nothing of MuJoCo. The MJCF (``models/pan_tilt.xml``)
names two joints, ``pan`` and ``tilt``, two bodies, ``pan_link`` (the disk) and
``tilt_link`` (the rod), and two motors named like the joints.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import mujoco
import numpy as np

from .dynamics import PlantParams
from ..errors import ModelError
from ..library import model_file

__all__ = ["DEFAULT_MODEL", "JOINTS", "OVERRIDABLE", "SOLVER_SETTINGS", "DRIVE_PARAMS", "load_model",
           "drive_joint", "is_compliant", "encoder_qadr", "cogging_params", "read_params", "torque_limits", "Plant"]

DEFAULT_MODEL = model_file()  # models/pan_tilt.xml, shipped in the package (pantilt_mj.library)
JOINTS = ("pan", "tilt")
# Per-joint overrides and the MJCF joint attribute each one sets.
_JOINT_ATTRS = {"J": "armature", "Fs": "frictionloss", "Fv": "damping"}
_BODY_PARAMS = ("m1", "m2", "l1", "l2")
# Solver settings of the dry-friction constraint (models/README.md, "Friction against a reference").
SOLVER_SETTINGS = ("timestep", "solreffriction", "solimpfriction", "noslip_iterations")
# The drive between command and link (models/README.md, "Compliance, backlash, actuator"); all per joint.
DRIVE_PARAMS = ("stiffness", "joint_damping", "backlash", "actuator_tau_s", "torque_constant_scale",
                "cogging_amplitude", "cogging_periods")
OVERRIDABLE = (*_JOINT_ATTRS, *_BODY_PARAMS, "torque_limit", *SOLVER_SETTINGS, *DRIVE_PARAMS)
MOTOR_SUFFIX = "_motor"  # a compliant joint's rotor hinge: "pan_motor", "tilt_motor"
# The rotor body of a compliant joint: MuJoCo needs a mass and inertia; the rotor's inertia is the armature J.
_ROTOR_MASS, _ROTOR_INERTIA = 1e-6, 1e-9


def _per_joint(name: str, value: object, current: np.ndarray) -> np.ndarray:
    """A per-joint value: a list of 2 numbers or a table ``{joint: number}``."""
    out = np.array(current, dtype=float)
    if isinstance(value, Mapping):
        for joint, v in value.items():
            if joint not in JOINTS:
                raise ModelError(f"plant.{name}.{joint}: unknown joint (joints are {', '.join(JOINTS)})")
            out[JOINTS.index(joint)] = _number(f"{name}.{joint}", v)
        return out
    if isinstance(value, (list, tuple, np.ndarray)) and len(value) == len(JOINTS):
        return np.array([_number(f"{name}[{i}]", v) for i, v in enumerate(value)])
    raise ModelError(f"plant.{name}: must be {len(JOINTS)} numbers or a table by joint name, got {value!r}")


def _number(name: str, v: object) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
        raise ModelError(f"plant.{name}: must be a number, got {v!r}")
    x = float(v)
    if not np.isfinite(x) or x < 0:
        raise ModelError(f"plant.{name}: must be finite and non-negative, got {v!r}")
    return x


def _positive(name: str, v: object) -> float:
    x = _number(name, v)
    if x <= 0:
        raise ModelError(f"plant.{name}: must be positive, got {v!r}")
    return x


def _element(kind: str, getter, name: str, path: Path):  # noqa: ANN001 - MjSpec element getters
    el = getter(name)
    if el is None:
        raise ModelError(f"{path}: no {kind} named {name!r} (the pan-tilt model needs it)")
    return el


def load_model(path: str | Path | None = None, overrides: Mapping[str, object] | None = None) -> mujoco.MjModel:
    """Compile the pan-tilt MJCF, applying parameter overrides.

    ``overrides`` keys (all optional): ``J``, ``Fs``, ``Fv`` (per joint: two
    numbers or ``{pan = .., tilt = ..}``), ``m1``, ``m2`` [kg], ``l1``, ``l2``
    [m] (the bodies' inertias, centre of mass and visual geoms follow),
    ``torque_limit`` (per joint, N·m), the friction solver settings
    (:data:`SOLVER_SETTINGS`, see ``_apply_solver``) and the drive
    (:data:`DRIVE_PARAMS`, see ``_apply_drive``; all off by default). Raises
    :class:`ModelError` naming the file or key on any problem.
    """
    path = Path(DEFAULT_MODEL if path is None else path)
    if not path.is_file():
        raise ModelError(f"{path}: model file not found")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # mujoco raises ValueError with a multi-line message
        raise ModelError(f"{path}: cannot parse MJCF: {' '.join(str(exc).split())}") from None
    joints = {j: _element("joint", spec.joint, j, path) for j in JOINTS}
    motors = {j: _element("actuator", spec.actuator, j, path) for j in JOINTS}
    pan = _element("body", spec.body, "pan_link", path)
    tilt = _element("body", spec.body, "tilt_link", path)
    overrides = dict(overrides or {})
    unknown = sorted(set(overrides) - set(OVERRIDABLE))
    if unknown:
        raise ModelError(f"plant.{unknown[0]}: unknown plant parameter (known: {', '.join(OVERRIDABLE)})")

    for key, attr in _JOINT_ATTRS.items():
        if key in overrides:
            cur = [float(np.atleast_1d(getattr(joints[j], attr))[0]) for j in JOINTS]
            for j, v in zip(JOINTS, _per_joint(key, overrides[key], np.array(cur))):
                if attr == "damping":
                    joints[j].damping[0] = v
                else:
                    setattr(joints[j], attr, v)
    if "torque_limit" in overrides:
        cur = [motors[j].ctrlrange[1] for j in JOINTS]
        for j, v in zip(JOINTS, _per_joint("torque_limit", overrides["torque_limit"], np.array(cur))):
            if v <= 0:
                raise ModelError(f"plant.torque_limit.{j}: must be positive, got {v}")
            motors[j].ctrlrange = [-v, v]

    if any(k in overrides for k in _BODY_PARAMS):
        m1 = _positive("m1", overrides.get("m1", pan.mass))
        m2 = _positive("m2", overrides.get("m2", tilt.mass))
        l1 = _positive("l1", overrides.get("l1", float(np.hypot(*tilt.pos[:2]))))
        old_l2 = 2.0 * float(np.linalg.norm(tilt.ipos))
        l2 = _positive("l2", overrides.get("l2", old_l2))
        ia = float(tilt.inertia[0])
        # Pan disk: ½ m1 l1² about the axis, ¼ m1 l1² across (eq 6, D11).
        pan.mass = m1
        pan.inertia = [0.25 * m1 * l1**2, 0.25 * m1 * l1**2, 0.5 * m1 * l1**2]
        tilt.pos = [l1, 0.0, tilt.pos[2]]
        # Tilt rod pivoted at one end: centre of mass at l2/2, m2 l2²/12 across.
        tilt.mass = m2
        tilt.ipos = [0.5 * l2, 0.0, 0.0]
        tilt.inertia = [ia, m2 * l2**2 / 12.0, m2 * l2**2 / 12.0]
        _rescale_visuals(spec, l1, l2, old_l2)
    _apply_solver(spec, overrides)
    _apply_drive(spec, joints, motors, overrides)

    spec.nuserdata = max(spec.nuserdata, 2)  # the compiled engine's state-block pointer (pantilt_mj.sim.engine)
    try:
        return spec.compile()
    except Exception as exc:
        raise ModelError(f"{path}: cannot compile MJCF: {' '.join(str(exc).split())}") from None


def _numbers(name: str, v: object, sizes: tuple[int, ...]) -> list[float]:
    if not isinstance(v, (list, tuple, np.ndarray)) or len(v) not in sizes:
        raise ModelError(f"plant.{name}: must be {' or '.join(map(str, sizes))} numbers, got {v!r}")
    out = [float(x) for x in v]
    if not all(np.isfinite(out)):
        raise ModelError(f"plant.{name}: must be finite, got {v!r}")
    return out


def _apply_solver(spec: mujoco.MjSpec, overrides: Mapping[str, object]) -> None:
    """The dry-friction solver settings: physics step, friction solref/solimp (every joint), noslip."""
    if "timestep" in overrides:
        spec.option.timestep = _positive("timestep", overrides["timestep"])
    if "solreffriction" in overrides:
        ref = _numbers("solreffriction", overrides["solreffriction"], (2,))
        if ref[0] <= 0 or ref[1] <= 0:
            raise ModelError(f"plant.solreffriction: time constant and damping ratio must be positive, got {ref}")
        for j in spec.joints:
            j.solref_friction = ref
    if "solimpfriction" in overrides:
        imp = _numbers("solimpfriction", overrides["solimpfriction"], (3, 5))
        if not (0 < imp[0] < 1 and 0 < imp[1] < 1 and imp[2] > 0):
            raise ModelError(f"plant.solimpfriction: needs 0 < dmin, dmax < 1 and width > 0, got {imp}")
        for j in spec.joints:
            cur = list(j.solimp_friction)
            j.solimp_friction = imp + cur[len(imp):]
    if "noslip_iterations" in overrides:
        v = overrides["noslip_iterations"]
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise ModelError(f"plant.noslip_iterations: must be a non-negative integer, got {v!r}")
        spec.option.noslip_iterations = int(v)


def _drive_values(name: str, overrides: Mapping[str, object], default: float) -> np.ndarray:
    if name not in overrides:
        return np.full(len(JOINTS), default)
    return _per_joint(name, overrides[name], np.full(len(JOINTS), default))


def _apply_drive(spec: mujoco.MjSpec, joints: dict, motors: dict, overrides: Mapping[str, object]) -> None:
    """Compliance, backlash and actuator dynamics; every one off by default (the rigid plant, bit-identical).

    A joint with a finite ``stiffness`` k [N·m/rad] becomes two masses: a
    rotor body on its own coaxial hinge ``<joint>_motor`` carries J, F_s, F_v
    and the motor; the link hinge keeps the link; a fixed tendon of length
    q_motor − q_link with stiffness k and damping ``joint_damping`` c
    [N·m·s/rad] joins them. ``backlash`` b [rad] makes the tendon's spring a
    dead band ``springlength = [−b/2, b/2]`` (no spring torque within it).
    ``actuator_tau_s`` τ [s] > 0 makes the motor a first-order lag on the
    command (``dyntype = filterexact``, ``actearly``); ``torque_constant_scale``
    is the motor's ``gear`` (applied torque = scale × command). Cogging is
    applied by the loop (``cogging_params``).
    """
    k = _drive_values("stiffness", overrides, np.inf)
    c = _drive_values("joint_damping", overrides, 0.0)
    b = _drive_values("backlash", overrides, 0.0)
    for name, values in (("joint_damping", c), ("backlash", b)):
        bad = [j for i, j in enumerate(JOINTS) if np.isinf(k[i]) and values[i] > 0]
        if bad:
            raise ModelError(f"plant.{name}.{bad[0]}: needs plant.stiffness for that joint (a compliant joint)")
    for i, j in enumerate(JOINTS):
        if np.isinf(k[i]):
            continue
        if k[i] <= 0:
            raise ModelError(f"plant.stiffness.{j}: must be positive, got {k[i]}")
        link = joints[j]
        body = link.parent
        rotor = body.parent.add_body(name=f"{j}{MOTOR_SUFFIX}", pos=body.pos, quat=body.quat)
        rotor.mass, rotor.inertia, rotor.explicitinertial = _ROTOR_MASS, [_ROTOR_INERTIA] * 3, True
        m = rotor.add_joint(name=f"{j}{MOTOR_SUFFIX}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=link.axis, pos=link.pos,
                            armature=link.armature, frictionloss=link.frictionloss,
                            solref_friction=link.solref_friction, solimp_friction=link.solimp_friction)
        m.damping[0] = link.damping[0]
        link.armature, link.frictionloss = 0.0, 0.0
        link.damping[0] = 0.0
        motors[j].target = f"{j}{MOTOR_SUFFIX}"
        t = spec.add_tendon(name=f"{j}_coupling", stiffness=k[i], damping=c[i], springlength=[-b[i] / 2, b[i] / 2])
        t.wrap_joint(f"{j}{MOTOR_SUFFIX}", 1.0)
        t.wrap_joint(j, -1.0)
    tau = _drive_values("actuator_tau_s", overrides, 0.0)
    gear = _drive_values("torque_constant_scale", overrides, 1.0)
    for i, j in enumerate(JOINTS):
        if tau[i] > 0:  # eq: τ_applied' = (command − τ_applied) / τ, integrated exactly over each physics step
            motors[j].dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT
            motors[j].dynprm[0] = tau[i]
            motors[j].actearly = True
        if "torque_constant_scale" in overrides:
            if gear[i] <= 0:
                raise ModelError(f"plant.torque_constant_scale.{j}: must be positive, got {gear[i]}")
            motors[j].gear[0] = gear[i]
    _drive_values("cogging_amplitude", overrides, 0.0)  # validated here, applied by the loop
    _drive_values("cogging_periods", overrides, 0.0)


def cogging_params(overrides: Mapping[str, object]) -> np.ndarray:
    """Cogging, shape (2, n): amplitude A [N·m] and periods N per joint revolution, per joint.

    The torque A sin(N q) acts on the drive (rotor) joint; MuJoCo has no
    element for it, so the loop applies it (``ClosedLoop.cogging``). A = 0
    (the default) applies nothing.
    """
    out = np.stack([_drive_values("cogging_amplitude", overrides, 0.0), _drive_values("cogging_periods", overrides, 0.0)])
    for i, j in enumerate(JOINTS):
        if out[0, i] > 0 and not (out[1, i] >= 1 and float(out[1, i]).is_integer()):
            raise ModelError(f"plant.cogging_periods.{j}: must be a whole number ≥ 1 with a cogging amplitude, "
                             f"got {out[1, i]:g}")
    return out


def drive_joint(model: mujoco.MjModel, joint: str) -> str:
    """The joint the motor drives: the rotor hinge of a compliant joint, else the joint itself."""
    name = f"{joint}{MOTOR_SUFFIX}"
    return name if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) >= 0 else joint


def is_compliant(model: mujoco.MjModel) -> bool:
    """Whether any joint has a rotor hinge (a two-mass drive)."""
    return any(drive_joint(model, j) != j for j in JOINTS)


def encoder_qadr(model: mujoco.MjModel, side: str | None = None) -> np.ndarray:
    """qpos addresses the encoder reads, shape (n,) int64: ``side`` "motor" (default on a compliant
    plant: the rotor angle, as on a real servo) or "link" (default on a rigid plant, where both are one)."""
    if side is None:
        side = "motor" if is_compliant(model) else "link"
    if side not in ("motor", "link"):
        raise ModelError(f"encoder.side: must be 'motor' or 'link', got {side!r}")
    names = [drive_joint(model, j) if side == "motor" else j for j in JOINTS]
    return np.array([model.joint(n).qposadr[0] for n in names], dtype=np.int64)


def _rescale_visuals(spec: mujoco.MjSpec, l1: float, l2: float, old_l2: float) -> None:
    """Keep the visual geoms on the bodies when l1 or l2 change (no physics effect)."""
    for name in ("turntable",):
        g = spec.geom(name)
        if g is not None:
            g.size = [l1, g.size[1], g.size[2]]
    yoke = spec.geom("yoke")
    if yoke is not None:
        yoke.pos = [l1, yoke.pos[1], yoke.pos[2]]
    arm = spec.geom("arm")
    if arm is not None:
        arm.fromto = [0.0, 0.0, 0.0, l2, 0.0, 0.0]
    for name in ("payload", "lens"):
        g = spec.geom(name)
        if g is not None:
            g.pos = [g.pos[0] - old_l2 + l2, g.pos[1], g.pos[2]]


def read_params(model: mujoco.MjModel) -> PlantParams:
    """The true plant parameters of a compiled pan-tilt model."""
    pan = model.body("pan_link").id
    tilt = model.body("tilt_link").id
    dof = [model.joint(drive_joint(model, j)).dofadr[0] for j in JOINTS]
    return PlantParams(
        m1=float(model.body_mass[pan]),
        m2=float(model.body_mass[tilt]),
        l1=float(np.hypot(*model.body_pos[tilt][:2])),
        l2=2.0 * float(np.linalg.norm(model.body_ipos[tilt])),
        J=tuple(model.dof_armature[dof]),
        Fs=tuple(model.dof_frictionloss[dof]),
        Fv=tuple(model.dof_damping[dof]),
        rod_axial_inertia=float(model.body_inertia[tilt][0]),
        g=float(-model.opt.gravity[2]),
    )


def torque_limits(model: mujoco.MjModel) -> np.ndarray:
    """Symmetric actuator torque limits (N·m), shape (n,), from ``ctrlrange``."""
    ids = [model.actuator(j).id for j in JOINTS]
    return np.abs(model.actuator_ctrlrange[ids]).min(axis=1)


class Plant:
    """A compiled pan-tilt model and its truth: the one way to change the model while it runs (scenario events).

    ``true``: the true :class:`PlantParams`, read back from the model (:func:`read_params`) after a change, so the
    metrics never see a stale value; after a payload it is the equivalent uniform rod (the tilt body's mass
    and centre of mass: the gravity torque exactly). After an inertial change (armature, payload)
    ``mj_setConst`` recomputes the model's derived constants (``dof_invweight0``, which sets the softness of
    the dry-friction constraint, ``body_subtreemass``, ...) on scratch data.
    """

    #: the per-joint parameters a change may set, and the MuJoCo array each lives in (on the drive joint)
    PARAMS = {"J": "dof_armature", "Fs": "dof_frictionloss", "Fv": "dof_damping"}

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self._dof = {j: int(model.joint(drive_joint(model, j)).dofadr[0]) for j in JOINTS}
        self._act = {j: int(model.actuator(j).id) for j in JOINTS}
        self._scratch: mujoco.MjData | None = None
        self._true: PlantParams | None = None
        self._tilt = model.body("tilt_link").id
        self._rod = (float(model.body_mass[self._tilt]), np.array(model.body_ipos[self._tilt], dtype=float),
                     np.array(model.body_inertia[self._tilt], dtype=float))

    @property
    def true(self) -> PlantParams:
        """The plant's true parameters now."""
        if self._true is None:
            self._true = read_params(self.model)
        return self._true

    def _changed(self, inertial: bool) -> None:
        if inertial:
            if self._scratch is None:
                self._scratch = mujoco.MjData(self.model)
            mujoco.mj_setConst(self.model, self._scratch)
        self._true = None  # read back when next asked for

    def param(self, name: str, joint: str) -> float:
        """The current value of per-joint parameter ``name`` (:data:`PARAMS`) of ``joint`` (SI)."""
        return float(getattr(self.model, self.PARAMS[name])[self._dof[joint]])

    def set_param(self, name: str, joint: str, value: float) -> None:
        """Set per-joint parameter ``name`` of ``joint`` to ``value`` (kg·m², N·m or N·m·s/rad)."""
        getattr(self.model, self.PARAMS[name])[self._dof[joint]] = value
        self._changed(inertial=name == "J")

    def check_payload(self) -> None:
        """ModelError unless the tilt rod lies along its body's x axis (where a payload is placed)."""
        _, ipos, _ = self._rod
        if not np.allclose(self.model.body_iquat[self._tilt], [1.0, 0.0, 0.0, 0.0]) or not np.allclose(ipos[1:], 0.0):
            raise ModelError("events: payload needs the tilt rod along its body's x axis (identity inertial frame)")

    def set_payload(self, mass: float) -> None:
        """A point mass ``mass`` (kg, 0: none) at the tilt rod's tip (distance l2 from the pivot): the tilt body's
        mass, centre of mass and inertia about it change together (parallel axes); the rod's axial inertia stays."""
        self.check_payload()
        m2, ipos, inertia = self._rod
        half = ipos[0]  # centre of mass of the rod at l2/2; the tip at l2 = 2·half
        M = m2 + mass
        c = (m2 * half + mass * 2.0 * half) / M
        d_rod, d_tip = half - c, 2.0 * half - c
        across = inertia[1] + m2 * d_rod**2 + mass * d_tip**2  # parallel axes, about the new centre of mass
        b = self._tilt
        self.model.body_mass[b] = M
        self.model.body_ipos[b] = [c, 0.0, 0.0]
        self.model.body_inertia[b] = [inertia[0], across, inertia[2] + m2 * d_rod**2 + mass * d_tip**2]
        self._changed(inertial=True)

    def torque_limit(self, joint: str) -> float:
        """The actuator's symmetric limit of ``joint`` (N·m, from ``ctrlrange``)."""
        return float(np.abs(self.model.actuator_ctrlrange[self._act[joint]]).min())

    def set_torque_limit(self, joint: str, value: float) -> None:
        """The actuator's ``ctrlrange`` of ``joint`` becomes ±``value`` (N·m)."""
        self.model.actuator_ctrlrange[self._act[joint]] = (-value, value)
