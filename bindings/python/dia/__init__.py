"""dia: run diffusion policies from Python, a thin ctypes layer over libdia (include/dia.h).

No compiled extension: only the standard library and numpy. The shared library is found
through the environment variable DIA_LIBRARY (a path to libdia.so; nothing else is tried),
else in the prefix this package is installed in (PREFIX/lib.../libdia.so.0), else in the
build trees next to this source tree (build*/lib/libdia.so), else by the system loader.

    import numpy as np, dia
    policy = dia.Policy.load("avoid.dia")
    session = dia.Session(policy, seed=0, deterministic=True)
    actions = session.act(np.zeros(policy.info.cond_steps * policy.info.obs_dim))
    # actions.shape == (horizon_steps, action_dim), raw units

Rules of include/dia.h hold here too: a Policy may be shared by threads, a Session is used
by one thread at a time. Every failure raises DiaError(status, message). Observations may
be any float array of the right total size; they are converted to contiguous float32.

Lifetime: a Session keeps its Policy's C handle alive. Policy.close() (or the end of its
with-block) while sessions are open only marks the policy closed: no new Session may be
made from it, and the C policy is freed when the last of its sessions closes. Integer
arguments are range-checked here (seed in [0, 2**64), max_batch in [1, 2**31)) because
ctypes would silently truncate them.
"""

from __future__ import annotations

import ctypes
import dataclasses
import enum
import glob
import os
import threading
from typing import Optional, Tuple, Union

import numpy as np

__all__ = ["DiaError", "Status", "PolicyInfo", "Policy", "Session", "version", "library_path"]


class Status(enum.IntEnum):
    """dia_status, value for value."""

    OK = 0
    NULL_ARGUMENT = 1
    SIZE_MISMATCH = 2
    NON_FINITE = 3
    IO = 4
    BAD_CHECKPOINT = 5
    UNSUPPORTED = 6
    OUT_OF_MEMORY = 7
    INVALID_ARGUMENT = 8


class DiaError(RuntimeError):
    """A dia call failed. .status is a Status (or the raw int if unknown), .message the
    library's dia_last_error_message()."""

    def __init__(self, status: int, message: str):
        try:
            self.status = Status(status)
        except ValueError:
            self.status = status
        self.message = message
        name = self.status.name if isinstance(self.status, Status) else str(status)
        super().__init__(f"{name}: {message}" if message else name)


# ---- the library ------------------------------------------------------------------------

class _PolicyInfo(ctypes.Structure):
    _fields_ = [
        ("struct_size", ctypes.c_size_t),
        ("schema_version", ctypes.c_uint32),
        ("obs_dim", ctypes.c_int32),
        ("action_dim", ctypes.c_int32),
        ("horizon_steps", ctypes.c_int32),
        ("act_steps", ctypes.c_int32),
        ("cond_steps", ctypes.c_int32),
        ("denoising_steps", ctypes.c_int32),
        ("ft_denoising_steps", ctypes.c_int32),
        ("task_name", ctypes.c_char_p),
        ("creator", ctypes.c_char_p),
    ]


class _SessionParams(ctypes.Structure):
    _fields_ = [
        ("struct_size", ctypes.c_size_t),
        ("seed", ctypes.c_uint64),
        ("deterministic", ctypes.c_int32),
        ("max_batch", ctypes.c_int32),
    ]


_c_float_p = ctypes.POINTER(ctypes.c_float)
_lib = None
_lib_path = None
_lib_lock = threading.Lock()


def _candidates():
    """Where libdia is looked for, in this order (README, "Use it in your project"):

    1. DIA_LIBRARY, a path to libdia.so: explicit, so nothing else is tried (a stale
       installed copy must never stand in for the build the caller named);
    2. the installed prefix: when this package is installed under PREFIX/lib/pythonX.Y/
       site-packages (pip, a venv) and `cmake --install` used the same PREFIX, the
       PREFIX/lib (or lib64, lib/<multiarch>) copy of libdia.so.<ABI major>;
    3. the build trees of the source tree this file sits in (build*/lib/libdia.so);
    4. the system loader's search path (e.g. /usr/local/lib after ldconfig).
    """
    env = os.environ.get("DIA_LIBRARY")
    if env:
        return [env]
    soname = "libdia.so.0"  # the ABI this module speaks: include/dia.h's DIA_VERSION_MAJOR
    here = os.path.dirname(os.path.abspath(__file__))
    found = []
    site = os.path.dirname(here)
    if os.path.basename(site) in ("site-packages", "dist-packages"):
        # PREFIX/lib/pythonX.Y/site-packages/dia, or Debian's PREFIX/lib/python3/dist-packages/dia
        prefix = os.path.normpath(os.path.join(site, "..", "..", ".."))
        for libdir in ["lib", "lib64"] + sorted(glob.glob(os.path.join(prefix, "lib", "*-linux-gnu"))):
            p = os.path.join(prefix, libdir, soname)
            if os.path.exists(p):
                found.append(p)
    repo = os.path.normpath(os.path.join(here, "..", "..", ".."))
    for pattern in ("build/lib/libdia.so", "build*/lib/libdia.so"):
        for p in sorted(glob.glob(os.path.join(repo, pattern))):
            if p not in found:
                found.append(p)
    found.append(soname)  # the system loader's search path
    return found


def _load_library():
    global _lib, _lib_path
    with _lib_lock:
        if _lib is not None:
            return _lib
        errors = []
        for path in _candidates():
            try:
                lib = ctypes.CDLL(path)
            except OSError as e:
                errors.append(f"{path}: {e}")
                continue
            _declare(lib)
            _lib, _lib_path = lib, path
            return lib
        raise OSError("dia: cannot load libdia.so (set DIA_LIBRARY to its path); tried:\n  "
                      + "\n  ".join(errors))


def _declare(lib):
    P = ctypes.c_void_p
    sigs = {
        "dia_version": (ctypes.c_uint32, []),
        "dia_version_string": (ctypes.c_char_p, []),
        "dia_status_string": (ctypes.c_char_p, [ctypes.c_int]),
        "dia_last_error_message": (ctypes.c_char_p, []),
        "dia_policy_load_file": (ctypes.c_int, [ctypes.c_char_p, ctypes.POINTER(P)]),
        "dia_policy_load_buffer": (ctypes.c_int, [ctypes.c_void_p, ctypes.c_size_t, ctypes.POINTER(P)]),
        "dia_policy_free": (None, [P]),
        "dia_policy_get_info": (ctypes.c_int, [P, ctypes.POINTER(_PolicyInfo)]),
        "dia_session_default_params": (_SessionParams, []),
        "dia_session_create": (ctypes.c_int, [P, ctypes.POINTER(_SessionParams), ctypes.POINTER(P)]),
        "dia_session_free": (None, [P]),
        "dia_session_reseed": (ctypes.c_int, [P, ctypes.c_uint64]),
        "dia_policy_act": (ctypes.c_int, [P, _c_float_p, ctypes.c_size_t, _c_float_p, ctypes.c_size_t]),
        "dia_policy_act_chain": (ctypes.c_int, [P, _c_float_p, ctypes.c_size_t, _c_float_p,
                                                ctypes.c_size_t, _c_float_p, ctypes.c_size_t]),
        "dia_policy_act_batch": (ctypes.c_int, [P, ctypes.c_size_t, _c_float_p, ctypes.c_size_t,
                                                _c_float_p, ctypes.c_size_t, _c_float_p,
                                                ctypes.c_size_t]),
    }
    for name, (restype, argtypes) in sigs.items():
        fn = getattr(lib, name)
        fn.restype = restype
        fn.argtypes = argtypes


def _check(status: int) -> None:
    if status != Status.OK:
        # The message is thread-local in the library and this thread made the failing call.
        msg = _lib.dia_last_error_message()
        raise DiaError(status, msg.decode("utf-8", "replace") if msg else "")


def library_path() -> str:
    """Path of the loaded libdia.so (loads it if needed)."""
    _load_library()
    return _lib_path


def version() -> str:
    """The library's version string, "major.minor.patch"."""
    return _load_library().dia_version_string().decode()


def _floats(a) -> np.ndarray:
    """A contiguous float32 copy/view of `a`, flattened. Sizes are checked by the library."""
    return np.ascontiguousarray(a, dtype=np.float32).reshape(-1)


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(_c_float_p)


class _Owned:
    """A libdia handle freed by close(): on garbage collection and at the end of a with-block."""

    def close(self) -> None:  # overridden
        raise NotImplementedError

    def __del__(self):
        self.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# ---- Policy -----------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class PolicyInfo:
    """dia_policy_info. obs_size = cond_steps*obs_dim floats in; actions (horizon_steps,
    action_dim) out; a chain is (ft_denoising_steps + 1, horizon_steps, action_dim)."""

    schema_version: int
    obs_dim: int
    action_dim: int
    horizon_steps: int
    act_steps: int
    cond_steps: int
    denoising_steps: int
    ft_denoising_steps: int
    task_name: str
    creator: str

    @property
    def obs_size(self) -> int:
        return self.cond_steps * self.obs_dim

    @property
    def action_shape(self) -> Tuple[int, int]:
        return (self.horizon_steps, self.action_dim)

    @property
    def chain_shape(self) -> Tuple[int, int, int]:
        return (self.ft_denoising_steps + 1, self.horizon_steps, self.action_dim)


def _int_in(name: str, value, lo: int, hi: int) -> int:
    """`value` as an int in [lo, hi]; bool and non-integral values are refused (TypeError),
    out-of-range ones raise ValueError instead of wrapping in ctypes."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"dia: {name} must be an int, got {type(value).__name__}")
    v = int(value)
    if not lo <= v <= hi:
        raise ValueError(f"dia: {name} = {v} is outside [{lo}, {hi}]")
    return v


_UINT64_MAX = 2**64 - 1
_INT32_MAX = 2**31 - 1


class Policy(_Owned):
    """An immutable loaded checkpoint (dia_policy). Use Policy.load or Policy.from_bytes."""

    def __init__(self, _handle: ctypes.c_void_p):
        self._lib = _load_library()
        self._handle = _handle
        self._lock = threading.Lock()
        self._sessions = 0      # open Sessions using _handle
        self._closed = False    # close() was called; free when _sessions drops to 0
        info = _PolicyInfo()
        info.struct_size = ctypes.sizeof(_PolicyInfo)
        _check(self._lib.dia_policy_get_info(self._handle, ctypes.byref(info)))
        self.info = PolicyInfo(
            schema_version=info.schema_version,
            obs_dim=info.obs_dim,
            action_dim=info.action_dim,
            horizon_steps=info.horizon_steps,
            act_steps=info.act_steps,
            cond_steps=info.cond_steps,
            denoising_steps=info.denoising_steps,
            ft_denoising_steps=info.ft_denoising_steps,
            task_name=(info.task_name or b"").decode("utf-8", "replace"),
            creator=(info.creator or b"").decode("utf-8", "replace"),
        )

    @classmethod
    def load(cls, path: Union[str, os.PathLike]) -> "Policy":
        """Loads and verifies a .dia file (DiaError IO / BAD_CHECKPOINT / UNSUPPORTED)."""
        lib = _load_library()
        handle = ctypes.c_void_p()
        _check(lib.dia_policy_load_file(os.fsencode(path), ctypes.byref(handle)))
        return cls(handle)

    @classmethod
    def from_bytes(cls, data: Union[bytes, bytearray, memoryview]) -> "Policy":
        """Loads from memory; the library copies and verifies the bytes."""
        lib = _load_library()
        buf = bytes(data)
        handle = ctypes.c_void_p()
        _check(lib.dia_policy_load_buffer(buf, len(buf), ctypes.byref(handle)))
        return cls(handle)

    def close(self) -> None:
        """Closes the policy: no new Session can be made from it. The C policy is freed now
        if no Session uses it, else when the last of its Sessions closes."""
        lock = getattr(self, "_lock", None)
        if lock is None:  # __init__ did not finish
            return
        with lock:
            self._closed = True
            self._free_if_unused_locked()

    @property
    def closed(self) -> bool:
        return self._closed

    def _free_if_unused_locked(self) -> None:
        if self._closed and self._sessions == 0 and self._handle:
            self._lib.dia_policy_free(self._handle)
            self._handle = None

    def _acquire(self):
        """A new Session's claim on the C handle (ValueError if the policy is closed)."""
        with self._lock:
            if self._closed or not self._handle:
                raise ValueError("dia.Session needs an open dia.Policy (this one is closed)")
            self._sessions += 1
            return self._handle

    def _release(self) -> None:
        with self._lock:
            self._sessions -= 1
            self._free_if_unused_locked()

    def __repr__(self):
        i = self.info
        return (f"dia.Policy(task={i.task_name!r}, obs={i.cond_steps}x{i.obs_dim}, "
                f"actions={i.horizon_steps}x{i.action_dim}, K={i.denoising_steps}, "
                f"K_ft={i.ft_denoising_steps})")


# ---- Session ----------------------------------------------------------------------------

class Session(_Owned):
    """Scratch and noise stream for one thread (dia_session).

    seed: Philox key; deterministic: evaluation sampling (True) or exploring sampling as in
    fine-tuning rollouts (False); max_batch: the largest n for act_batch."""

    def __init__(self, policy: Policy, seed: int = 0, deterministic: bool = True,
                 max_batch: int = 1):
        self._handle = None
        self._policy = None
        if not isinstance(policy, Policy):
            raise ValueError("dia.Session needs an open dia.Policy")
        seed = _int_in("seed", seed, 0, _UINT64_MAX)
        max_batch = _int_in("max_batch", max_batch, 1, _INT32_MAX)
        self._lib = policy._lib
        policy_handle = policy._acquire()
        try:
            params = self._lib.dia_session_default_params()
            params.seed = seed
            params.deterministic = 1 if deterministic else 0
            params.max_batch = max_batch
            handle = ctypes.c_void_p()
            _check(self._lib.dia_session_create(policy_handle, ctypes.byref(params),
                                                ctypes.byref(handle)))
        except BaseException:
            policy._release()
            raise
        # The policy's C handle stays alive until this session releases it (include/dia.h:
        # free a policy only after its sessions).
        self._policy = policy
        self._handle = handle
        self.max_batch = max_batch
        self.info = policy.info

    def close(self) -> None:
        if getattr(self, "_handle", None):
            self._lib.dia_session_free(self._handle)
            self._handle = None
        policy, self._policy = getattr(self, "_policy", None), None
        if policy is not None:
            policy._release()

    def _live(self):
        if not self._handle:
            raise ValueError("dia.Session is closed")
        return self._handle

    def reseed(self, seed: int) -> None:
        """Restarts the noise stream at `seed` (the call counter returns to 0)."""
        _check(self._lib.dia_session_reseed(self._live(), _int_in("seed", seed, 0, _UINT64_MAX)))

    def act(self, obs) -> np.ndarray:
        """Raw observation history (cond_steps*obs_dim floats, oldest first) -> raw action
        chunk, shape (horizon_steps, action_dim)."""
        o = _floats(obs)
        actions = np.empty(self.info.action_shape, dtype=np.float32)
        _check(self._lib.dia_policy_act(self._live(), _ptr(o), o.size, _ptr(actions),
                                        actions.size))
        return actions

    def act_chain(self, obs) -> Tuple[np.ndarray, np.ndarray]:
        """As act, also returning the chain (ft_denoising_steps+1, horizon_steps,
        action_dim) in normalised units: entry 0 is the input of the first fine-tuned step."""
        o = _floats(obs)
        actions = np.empty(self.info.action_shape, dtype=np.float32)
        chain = np.empty(self.info.chain_shape, dtype=np.float32)
        _check(self._lib.dia_policy_act_chain(self._live(), _ptr(o), o.size, _ptr(actions),
                                              actions.size, _ptr(chain), chain.size))
        return actions, chain

    def act_batch(self, obs, return_chain: bool = False):
        """n observations at once: obs (n, cond_steps*obs_dim) (or (n, cond_steps, obs_dim))
        -> actions (n, horizon_steps, action_dim) [, chain (n, K_ft+1, horizon_steps,
        action_dim)]. Sample i gets the noise of the i-th of n consecutive act calls."""
        arr = np.asarray(obs)
        if arr.ndim < 1 or arr.shape[0] < 1:
            raise DiaError(Status.SIZE_MISMATCH, "act_batch needs obs of shape (n, obs_size), n >= 1")
        n = int(arr.shape[0])
        o = _floats(arr)
        actions = np.empty((n,) + self.info.action_shape, dtype=np.float32)
        if return_chain:
            chain = np.empty((n,) + self.info.chain_shape, dtype=np.float32)
            chain_ptr, chain_len = _ptr(chain), chain.size
        else:
            chain, chain_ptr, chain_len = None, None, 0
        _check(self._lib.dia_policy_act_batch(self._live(), n, _ptr(o), o.size, _ptr(actions),
                                              actions.size, chain_ptr, chain_len))
        return (actions, chain) if return_chain else actions
