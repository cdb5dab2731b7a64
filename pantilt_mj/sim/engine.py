"""The compiled engine: the whole control tick inside MuJoCo's ``mjcb_control``, no Python per physics step.

:func:`control` is a ``numba.cfunc`` with MuJoCo's callback signature
``void(const mjModel*, mjData*)``, installed with ``mujoco.set_mjcb_control``
for the duration of a run only (:class:`CompiledEngine`). MuJoCo then calls
native code at every physics step, without the GIL: the clock check, and at a
control tick the same kernel as the Python engine, :func:`pantilt_mj.sim.tick._tick`
(desired sample → encoder → observer → law → saturation → record row →
divergence check), so both engines write the same record to the bit.

Compiled once and cached (``cache=True``, numba's on-disk cache beside this
file): nothing is compiled per run. What a run owns reaches the callback at
run time through the ``mjData`` it is called with:

* ``d.userdata[0]`` holds the address of the run's **state block**, an int64
  array (:data:`HEADER` slots, then 4 slots per array: address, 3 shape
  entries), and ``d.userdata[1]`` that address XOR :data:`MAGIC` XOR the
  data's own address; a data whose two words do not match (another model's
  data, a scratch data, a data after its run, a copy of the run's data) is
  left alone. :func:`pantilt_mj.plant.model.load_model` sizes every
  model with ``nuserdata ≥ 2``; the engine owns ``userdata[0:2]``.
* ``qpos``, ``qvel``, ``qacc``, ``ctrl``, ``qfrc_applied`` and ``time`` are
  read from the ``mjData`` struct at byte offsets found at import
  (:func:`mjdata_offsets`: the arrays' data pointers and a sentinel time are
  searched for in the struct at ``MjData._address``).

**Struct layout and the cache.** The offsets are compile-time constants of the
kernel. numba's cache does not see the values of globals, so a kernel cached
under one MuJoCo build would read the wrong fields under another. The kernel
therefore reports the offsets it was compiled with (called with a null model
pointer, it writes them into the buffer it gets as data and returns); at
import, :func:`_checked_kernel` compares them with the offsets found in this
process. Where they differ, numba's cache of the kernel is flushed and the
kernel compiled again (and cached anew); where they still differ, import
fails (``RuntimeError``) rather than run a kernel against another layout.

**Faults.** A non-finite state or torque, or a divergence bound, is a status
code of the kernel, as in the Python engine: ticking stops, ``ctrl`` is zeroed,
and the run ends ``diverged`` with the reason. An exception inside the kernel
(e.g. a division by zero; numba prints it on stderr as unraisable) leaves the
status ``STATUS_FAULT`` and the joints' ``ctrl`` zero: that tick is void, the
run ends ``failed`` (the code's fault, not the loop's), the process goes on; the Python engine does the
same.

**Adding a tick argument.** An array argument of ``_tick``: one line in
:meth:`pantilt_mj.sim.loop.ClosedLoop.tick_arrays`, one line in the ``_tick``
call of :func:`control`, with the getter of its dtype and dimension
(``_f1``/``_f2``/``_f3``/``_i1``) and the next array index, and its kind in
:data:`ARRAY_KINDS`. A scalar: a header slot (below) and one line each in
:meth:`CompiledEngine.push` and :func:`control`.
"""

from __future__ import annotations

import ctypes
import math
import sys
import threading

import mujoco
import numba
import numpy as np
from numba import carray, types
from numba.core import cgutils
from numba.extending import intrinsic

from ..control.kernel import ptr as _ptr
from ..kernel_cache import is_cold
from .tick import REASONS, STATUS_FAULT, STATUS_OK, _tick, loop_callback_installed, register_run_callback

__all__ = ["CompiledEngine", "MAGIC", "HEADER", "mjdata_offsets", "control", "kernel_offsets"]

MAGIC = 0x5A17_7117_C0DE_0001
# Header slots of the state block (int64; the float ones hold float64 bits).
K, STOP, STATUS, NQ, NV, NU, DT, TIMESTEP, T_NEXT, ENTRY, TRUE_STATE, K0 = range(12)
HEADER = 12  # K0: the first tick of the loop's window (row 0 of its window arrays)
_SLOTS = 4  # per array: address, shape[0], shape[1], shape[2]

# The mjData fields the kernel reads, in this order.
MJDATA_FIELDS = ("time", "userdata", "qpos", "qvel", "qacc", "ctrl", "qfrc_applied")


_PROBE_MJCF = """<mujoco><size nuserdata="2"/><worldbody><body><joint name="j"/><geom size="0.1"/></body></worldbody>
<actuator><motor joint="j"/></actuator></mujoco>"""


def mjdata_offsets() -> tuple[int, ...]:
    """Byte offsets of :data:`MJDATA_FIELDS` inside this MuJoCo build's ``mjData`` struct.

    Pointer fields: the struct is read page by page from ``MjData._address``
    for the word that equals the array's data address; where several fields
    hold that address (zero-size arrays before the field point where it
    starts), the field is the last of them. ``time``: the word that holds a
    sentinel written to ``d.time`` (two sentinels, to rule out a coincidence).
    Raises ``RuntimeError`` when a field is not found uniquely.
    """
    m = mujoco.MjModel.from_xml_string(_PROBE_MJCF)
    d = mujoco.MjData(m)
    targets = {name: getattr(d, name).ctypes.data for name in MJDATA_FIELDS[1:]}
    if len(set(targets.values())) != len(targets):
        raise RuntimeError("mjdata_offsets: the probe model's arrays share addresses")
    page = 4096
    words = np.zeros(0, dtype=np.int64)
    base = d._address
    found: dict[str, int] = {}
    sentinels = (math.pi * 1e7 + 0.123, math.e * 1e7 + 0.456)
    time_at: list[set[int]] = [set(), set()]

    def complete() -> bool:  # every field found, and the word after each is read and is another address
        return len(found) == len(targets) and all(i + 1 < len(words) and words[i + 1] != targets[n]
                                                  for n, i in found.items())

    while not complete():
        if len(words) * 8 >= 1 << 20:
            raise RuntimeError(f"mjdata_offsets: not all of {MJDATA_FIELDS} found in the first MiB of mjData")
        # read to the end of the next page (mapped: the struct extends past every field searched for)
        end = (base + (len(words) + 1) * 8 + page - 1) // page * page
        n_new = (end - base) // 8
        new = np.empty(n_new, dtype=np.int64)
        for s, t in enumerate(sentinels):
            d.time = t
            ctypes.memmove(new.ctypes.data, base, n_new * 8)
            time_at[s].update(int(i) for i in np.flatnonzero(new.view(np.float64) == t))
        words = new
        for name, addr in targets.items():
            hits = np.flatnonzero(words == addr)
            if len(hits):
                found[name] = int(hits[-1])
    t_words = time_at[0] & time_at[1]
    if len(t_words) != 1:
        raise RuntimeError(f"mjdata_offsets: time found at {len(t_words)} places in mjData")
    off = {"time": 8 * t_words.pop(), **{n: 8 * i for n, i in found.items()}}
    return tuple(off[n] for n in MJDATA_FIELDS)


OFFSETS = mjdata_offsets()
# Compile-time constants of the kernel, in words (8 bytes): checked at import, see the module docstring.
_W_TIME, _W_USERDATA, _W_QPOS, _W_QVEL, _W_QACC, _W_CTRL, _W_QFRC = (o // 8 for o in OFFSETS)
_NWORDS = max(OFFSETS) // 8 + 1


@intrinsic
def _addr(typingctx, ptr):  # noqa: ANN001, ANN202 - numba intrinsic
    """A ``void*`` as an integer address."""
    if ptr != types.voidptr:
        return None

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        return builder.ptrtoint(args[0], cgutils.intp_t)

    return types.intp(types.voidptr), codegen


@numba.njit(cache=True)
def _f1(b, i):  # noqa: ANN001, ANN202
    a = HEADER + _SLOTS * i
    return carray(_ptr(b[a]), (b[a + 1],), np.float64)


@numba.njit(cache=True)
def _f2(b, i):  # noqa: ANN001, ANN202
    a = HEADER + _SLOTS * i
    return carray(_ptr(b[a]), (b[a + 1], b[a + 2]), np.float64)


@numba.njit(cache=True)
def _f3(b, i):  # noqa: ANN001, ANN202
    a = HEADER + _SLOTS * i
    return carray(_ptr(b[a]), (b[a + 1], b[a + 2], b[a + 3]), np.float64)


@numba.njit(cache=True)
def _i1(b, i):  # noqa: ANN001, ANN202
    a = HEADER + _SLOTS * i
    return carray(_ptr(b[a]), (b[a + 1],), np.int64)


# dtype and dimension of each array of ClosedLoop.tick_arrays(), as control() unpacks them
ARRAY_KINDS = ("i1", "i1", "i1",            # qadr, dadr, uadr
               "f3", "f2", "f2",            # desired, noise, disturbance
               "f1", "f2", "i1",            # encoder params, buf, head
               "f3", "f2", "f2",            # observer Ad, Bd, x
               "f2", "i1",                  # the controller's gains, its kernel's argument block
               "f2", "f2", "f2", "f2", "f2",  # work, est, law out, signals, record (row k - K0 goes to _tick)
               "i1", "f2",                  # encoder qpos addresses, cogging
               "f1", "f2", "f2")            # acceleration sensor params, state, noise (after the kind and flag)


if is_cold(__file__, "control") and sys.stderr.isatty():  # the first run after an install: say why it is silent
    print("pantilt-mj: compiling the control kernels (the first run after an install or an update only, "
          "about 30 s)", file=sys.stderr, flush=True)


@numba.cfunc(types.void(types.voidptr, types.voidptr), cache=True)
def control(m, d):  # noqa: ANN001, ANN201 - the mjcb_control signature
    """``mjcb_control``: one control tick when ``d.time`` has reached the run's next tick time."""
    dw = carray(d, (_NWORDS,), np.int64)
    if _addr(m) == 0:  # the layout probe: report the compiled-in offsets
        dw[0], dw[1], dw[2], dw[3] = _W_TIME * 8, _W_USERDATA * 8, _W_QPOS * 8, _W_QVEL * 8
        dw[4], dw[5], dw[6] = _W_QACC * 8, _W_CTRL * 8, _W_QFRC * 8
        return
    ud = carray(_ptr(dw[_W_USERDATA]), (2,), np.int64)
    if ud[0] == 0 or ud[1] != (ud[0] ^ MAGIC ^ _addr(d)):
        return  # not a data this engine runs (a copy made with mj_copyData carries the words, not the address)
    b = carray(_ptr(ud[0]), (HEADER,), np.int64)
    bf = carray(_ptr(ud[0]), (HEADER,), np.float64)
    k = b[K]
    if k >= b[STOP] or carray(d, (_NWORDS,), np.float64)[_W_TIME] < bf[T_NEXT]:
        return
    b = carray(_ptr(ud[0]), (HEADER + _SLOTS * len(ARRAY_KINDS),), np.int64)
    qpos = carray(_ptr(dw[_W_QPOS]), (b[NQ],), np.float64)
    qvel = carray(_ptr(dw[_W_QVEL]), (b[NV],), np.float64)
    qacc = carray(_ptr(dw[_W_QACC]), (b[NV],), np.float64)
    ctrl = carray(_ptr(dw[_W_CTRL]), (b[NU],), np.float64)
    qfrc = carray(_ptr(dw[_W_QFRC]), (b[NV],), np.float64)
    uadr = _i1(b, 2)
    # a fault inside _tick (an exception: numba prints it and returns) leaves these: stopped, ctrl zero
    stop, b[STOP], b[STATUS] = b[STOP], k, STATUS_FAULT
    for j in range(uadr.shape[0]):
        ctrl[uadr[j]] = 0.0
    i = k - b[K0]
    status = _tick(
        k, i, bf[DT], qpos, qvel, qacc, ctrl, qfrc,
        _i1(b, 0), _i1(b, 1), uadr,
        _f3(b, 3), _f2(b, 4), _f2(b, 5),
        _f1(b, 6), _f2(b, 7), _i1(b, 8),
        _f3(b, 9), _f2(b, 10), _f2(b, 11),
        _f2(b, 12), _i1(b, 13),
        _f2(b, 14), _f2(b, 15), _f2(b, 16), _f2(b, 17), _f2(b, 18)[i],
        _i1(b, 19), _f2(b, 20), b[ENTRY], b[TRUE_STATE] != 0,
        _f1(b, 21), _f2(b, 22), _f2(b, 23),
    )
    if status == STATUS_FAULT:  # the kernel raised: that tick is void (stopped before it, ctrl zero)
        return
    k += 1
    b[K] = k
    bf[T_NEXT] = k * bf[DT] - 0.5 * bf[TIMESTEP]
    b[STATUS] = status
    b[STOP] = stop
    if status != STATUS_OK:
        b[STOP] = k
        ctrl[:] = 0.0


def kernel_offsets(kernel: numba.core.ccallback.CFunc) -> tuple[int, ...]:
    """The mjData offsets ``kernel`` was compiled with (it is called with a null model pointer)."""
    buf = np.zeros(max(_NWORDS, len(MJDATA_FIELDS)), dtype=np.int64)
    kernel.ctypes(None, ctypes.c_void_p(buf.ctypes.data))
    return tuple(int(x) for x in buf[: len(MJDATA_FIELDS)])


def _checked_kernel(kernel: numba.core.ccallback.CFunc, offsets: tuple[int, ...]) -> numba.core.ccallback.CFunc:
    """``kernel`` if it was compiled for ``offsets``; else a fresh compile (re-cached), or RuntimeError."""
    if kernel_offsets(kernel) == offsets:
        return kernel
    kernel._cache.flush()  # a cache from another MuJoCo build's layout: drop it
    fresh = numba.cfunc(kernel._sig, cache=True)(kernel.__wrapped__)
    got = kernel_offsets(fresh)
    if got != offsets:
        raise RuntimeError(f"pantilt_mj.sim.engine: the compiled tick reads mjData at {got}, this MuJoCo "
                           f"{mujoco.__version__} has its fields at {offsets}; refusing to run it")
    return fresh


control = _checked_kernel(control, OFFSETS)
register_run_callback(lambda cb: cb is control.ctypes)


class _Installed:
    """:func:`control` is ``mjcb_control`` while at least one compiled run is entered (runs on several
    threads share it: each reads its own data's state block); the last one out restores the previous
    callback."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._users = 0
        self._prev: object = None

    def __enter__(self) -> None:
        with self._lock:
            if self._users == 0:
                if loop_callback_installed():  # a Python-engine run in progress
                    raise RuntimeError("a Python-engine run is in progress in this process (mjcb_control is "
                                       "process-global); compiled runs wait for it to end")
                self._prev = mujoco.get_mjcb_control()
                mujoco.set_mjcb_control(control.ctypes)
            self._users += 1

    def __exit__(self, *exc: object) -> None:
        with self._lock:
            self._users -= 1
            if self._users == 0:
                mujoco.set_mjcb_control(self._prev)
                self._prev = None


_INSTALLED = _Installed()


class CompiledEngine:
    """Runs a :class:`~pantilt_mj.sim.loop.ClosedLoop`'s ticks in :func:`control`.

    A context manager: on entry the loop's data gets the state block's address
    in ``userdata[0:2]`` and :func:`control` becomes ``mjcb_control``; on exit
    (also on exceptions and Ctrl-C) the loop's state is read back, the
    userdata words are cleared and, when no other compiled run is in progress
    (loops on other threads), the previous callback restored.
    :meth:`step` runs physics steps: the loop's clock and stop tick go to the
    block before, the tick count and status come back after.
    """

    def __init__(self, loop: "ClosedLoop") -> None:  # noqa: F821 - sim.loop imports this module, not the reverse
        m = loop.model
        if m.nuserdata < 2:
            raise RuntimeError("the compiled engine needs a model with nuserdata >= 2 (plant.load_model sets it)")
        self.loop = loop
        self.block = np.zeros(HEADER + _SLOTS * len(ARRAY_KINDS), dtype=np.int64)
        self._fblock = self.block.view(np.float64)
        self._packed: tuple[np.ndarray, ...] = ()

    def push(self) -> None:
        """Loop state into the state block, and the arrays' addresses when they are not the ones last packed."""
        loop, b, bf = self.loop, self.block, self._fblock
        m = loop.model
        b[K], b[STOP], b[STATUS] = loop._k, loop._stop, STATUS_OK
        b[NQ], b[NV], b[NU] = m.nq, m.nv, m.nu
        b[ENTRY], b[TRUE_STATE] = loop.law.entry, int(loop.true_state)  # the controller kernel's C entry
        b[K0] = loop._k0
        bf[DT], bf[TIMESTEP], bf[T_NEXT] = loop.control_dt, m.opt.timestep, loop._t_next
        arrays = loop.tick_arrays()
        if len(arrays) != len(self._packed) or any(a is not p for a, p in zip(arrays, self._packed)):
            self._pack(arrays)

    def _pack(self, arrays: tuple[np.ndarray, ...]) -> None:
        """Addresses and shapes into the block, each array checked (dtype, dimension, C order) first."""
        if len(arrays) != len(ARRAY_KINDS):
            raise RuntimeError(f"tick_arrays gives {len(arrays)} arrays, the compiled tick unpacks {len(ARRAY_KINDS)}")
        for i, (a, kind) in enumerate(zip(arrays, ARRAY_KINDS)):
            want = np.float64 if kind[0] == "f" else np.int64
            if a.dtype != want or a.ndim != int(kind[1]) or not a.flags.c_contiguous:
                raise RuntimeError(f"tick array {i}: {a.dtype} {a.ndim}-d, the compiled tick expects {kind} C-ordered")
        for i, a in enumerate(arrays):
            s = HEADER + _SLOTS * i
            self.block[s] = a.ctypes.data
            self.block[s + 1 : s + 1 + a.ndim] = a.shape
        self._packed = arrays  # held: the addresses stay valid while the block is in use

    def pull(self) -> None:
        """Tick count, clock and status from the state block into the loop."""
        loop, b = self.loop, self.block
        loop._k = int(b[K])
        loop._t_next = float(self._fblock[T_NEXT])
        loop.record.size = loop._k - loop._k0
        if b[STATUS] != STATUS_OK and not loop._reason:
            loop._stop = int(b[STOP])
            loop._reason = REASONS[int(b[STATUS])]

    def step(self, nstep: int) -> None:
        """``nstep`` physics steps with the compiled tick."""
        self.push()
        try:
            mujoco.mj_step(self.loop.model, self.loop.data, nstep)
        finally:
            self.pull()

    def __enter__(self) -> "CompiledEngine":
        self.push()
        _INSTALLED.__enter__()
        ud = self.loop.data.userdata.view(np.int64)
        addr = int(self.block.ctypes.data)
        ud[0], ud[1] = addr, addr ^ MAGIC ^ self.loop.data._address
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            _INSTALLED.__exit__(*exc)
        finally:
            self.pull()
            self.loop.data.userdata.view(np.int64)[:2] = 0
