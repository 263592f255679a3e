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
arguments are range-checked here (seed in [0, 2**64), max_batch and threads in [1, 2**31))
because ctypes would silently truncate them.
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

__all__ = ["DiaError", "Status", "PolicyInfo", "Policy", "Session", "Trainer", "TrainerInfo", "version",
           "library_path", "train_library_path"]


class Status(enum.IntEnum):
    """dia_status, value for value. Python cannot include dia.h, so this is a copy;
    tests/runtime/test_python_binding.py (HeaderFacts) compares it with the header and with
    libdia's dia_status_string, and fails when they drift apart."""

    OK = 0
    NULL_ARGUMENT = 1
    SIZE_MISMATCH = 2
    NON_FINITE = 3
    IO = 4
    BAD_CHECKPOINT = 5
    UNSUPPORTED = 6
    OUT_OF_MEMORY = 7
    INVALID_ARGUMENT = 8
    CALL_ORDER = 9
    TRAINER_FAILED = 10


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
        ("threads", ctypes.c_int32),  # since dia 0.3
        ("weights", ctypes.c_int32),  # since dia 0.4 (0 = the checkpoint's format; in 0.3's padding)
    ]


_c_float_p = ctypes.POINTER(ctypes.c_float)
_lib = None
_lib_path = None
_lib_lock = threading.Lock()


def _candidates():
    """Where libdia is looked for, in this order (docs/USING.md, "Use it in your project"):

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
        "dia_policy_serialize": (ctypes.c_int, [P, ctypes.c_void_p, ctypes.c_size_t,
                                                ctypes.POINTER(ctypes.c_size_t)]),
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
        "dia_policy_act_begin": (ctypes.c_int, [P, _c_float_p, ctypes.c_size_t]),
        "dia_policy_act_step": (ctypes.c_int, [P, ctypes.c_int32, ctypes.POINTER(ctypes.c_int32)]),
        "dia_policy_act_end": (ctypes.c_int, [P, _c_float_p, ctypes.c_size_t, _c_float_p, ctypes.c_size_t]),
        "dia_policy_act_cancel": (ctypes.c_int, [P]),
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
    fine-tuning rollouts (False); max_batch: the largest n for act_batch; threads: how
    many threads act_batch splits a batch over (1 .. 256; the results are bit-identical to
    threads=1, include/dia.h dia_session_params.threads); weights: the actors' weight
    format, "checkpoint" (the file's own), "fp32" or "bf16" (since dia 0.4,
    dia_session_params.weights; docs/RUNTIME.md "bf16 weights")."""

    _WEIGHTS = {"checkpoint": 0, "fp32": 1, "bf16": 2}

    def __init__(self, policy: Policy, seed: int = 0, deterministic: bool = True,
                 max_batch: int = 1, threads: int = 1, weights: str = "checkpoint"):
        self._handle = None
        self._policy = None
        if not isinstance(policy, Policy):
            raise ValueError("dia.Session needs an open dia.Policy")
        seed = _int_in("seed", seed, 0, _UINT64_MAX)
        max_batch = _int_in("max_batch", max_batch, 1, _INT32_MAX)
        threads = _int_in("threads", threads, 1, _INT32_MAX)  # the library checks the cap
        if weights not in Session._WEIGHTS:
            raise ValueError(f"weights must be one of {sorted(Session._WEIGHTS)}, got {weights!r}")
        self._lib = policy._lib
        policy_handle = policy._acquire()
        try:
            params = self._lib.dia_session_default_params()
            params.seed = seed
            params.deterministic = 1 if deterministic else 0
            params.max_batch = max_batch
            params.threads = threads
            params.weights = Session._WEIGHTS[weights]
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
        self.threads = threads
        self.weights = weights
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

    # ---- anytime act (include/dia.h "Anytime act"): one act call in bounded pieces ----

    def act_begin(self, obs) -> None:
        """Starts a chain on a raw observation history (takes the next call index)."""
        o = _floats(obs)
        _check(self._lib.dia_policy_act_begin(self._live(), _ptr(o), o.size))

    def act_step(self, max_steps: int) -> bool:
        """Runs at most max_steps denoising steps of the chain; True when all K have run."""
        done = ctypes.c_int32(0)
        _check(self._lib.dia_policy_act_step(self._live(), _int_in("max_steps", max_steps, 0, _INT32_MAX),
                                             ctypes.byref(done)))
        return bool(done.value)

    def act_end(self, return_chain: bool = False):
        """Finishes a done chain: the actions (and chain) act / act_chain would have given."""
        actions = np.empty(self.info.action_shape, dtype=np.float32)
        chain = np.empty(self.info.chain_shape, dtype=np.float32) if return_chain else None
        _check(self._lib.dia_policy_act_end(self._live(), _ptr(actions), actions.size,
                                            _ptr(chain) if return_chain else None,
                                            chain.size if return_chain else 0))
        return (actions, chain) if return_chain else actions

    def act_cancel(self) -> None:
        """Drops the chain in progress, if any."""
        _check(self._lib.dia_policy_act_cancel(self._live()))


# ---- Trainer (include/dia_train.h, libdia_train.so) -----------------------------------------

class _TrainerParams(ctypes.Structure):
    _fields_ = [("struct_size", ctypes.c_size_t), ("run_dir", ctypes.c_char_p)]


class _TrainerInfo(ctypes.Structure):
    _fields_ = [(name, ctypes.c_int32) for name in (
        "n_envs", "obs_dim", "cond_steps", "action_dim", "horizon_steps", "act_steps", "n_steps",
        "n_train_itr", "iteration", "decision", "expects", "failed")]
    _fields_ = [("struct_size", ctypes.c_size_t)] + _fields_


class _ObserveExtras(ctypes.Structure):
    _fields_ = [
        ("struct_size", ctypes.c_size_t),
        ("final_obs", _c_float_p),
        ("final_obs_len", ctypes.c_size_t),
        ("steps_executed", ctypes.POINTER(ctypes.c_int32)),
        ("success_step", ctypes.POINTER(ctypes.c_int32)),
    ]


_METRIC_NAMES = (
    "train_return", "train_success", "train_time_to_success", "eval_return", "eval_success",
    "approx_kl", "clipfrac", "ratio", "pg_loss", "v_loss", "explained_variance", "adv_out_std",
    "adv_in_std", "c_b", "adv_in_out_corr", "q_return_corr", "q_sd_ratio", "q_loss", "vk_loss")


class _TrainerMetrics(ctypes.Structure):
    _fields_ = ([("struct_size", ctypes.c_size_t), ("itr", ctypes.c_int32),
                 ("train_episodes", ctypes.c_int32), ("env_steps", ctypes.c_int64)]
                + [(n, ctypes.c_double) for n in _METRIC_NAMES]
                + [("minibatches", ctypes.c_int32), ("reserved0", ctypes.c_int32)]
                + [(n, ctypes.c_double) for n in ("actor_lr", "critic_lr", "t_rollout", "t_advantage",
                                                   "t_update", "t_critics", "t_eval", "t_total")])


_train_lib = None
_train_lib_path = None
# Its own lock: finding libdia_train asks where libdia is (library_path(), which takes
# _lib_lock), so holding _lib_lock here deadlocked every lookup without DIA_TRAIN_LIBRARY.
_train_lib_lock = threading.Lock()


def _train_candidates():
    """DIA_TRAIN_LIBRARY (explicit: nothing else is tried), else libdia_train next to the
    loaded libdia.so (the build tree or the prefix), else the system loader."""
    env = os.environ.get("DIA_TRAIN_LIBRARY")
    if env:
        return [env]
    here = os.path.dirname(os.path.realpath(library_path()))
    found = [os.path.join(here, n) for n in ("libdia_train.so.0", "libdia_train.so")
             if os.path.exists(os.path.join(here, n))]
    found.append("libdia_train.so.0")
    return found


def _load_train_library():
    global _train_lib, _train_lib_path
    _load_library()  # libdia first: libdia_train needs it, and its policies are libdia's
    with _train_lib_lock:
        if _train_lib is not None:
            return _train_lib
        errors = []
        for path in _train_candidates():
            try:
                lib = ctypes.CDLL(path)
            except OSError as e:
                errors.append(f"{path}: {e}")
                continue
            P = ctypes.c_void_p
            fp, u8p, dp = _c_float_p, ctypes.POINTER(ctypes.c_uint8), ctypes.POINTER(ctypes.c_double)
            sigs = {
                "dia_trainer_last_error_message": (ctypes.c_char_p, []),
                "dia_trainer_default_params": (_TrainerParams, []),
                "dia_trainer_create": (ctypes.c_int, [ctypes.c_char_p, ctypes.c_char_p, P, ctypes.c_int32,
                                                      ctypes.POINTER(_TrainerParams), ctypes.POINTER(P)]),
                "dia_trainer_resume": (ctypes.c_int, [ctypes.c_char_p, ctypes.POINTER(P)]),
                "dia_trainer_free": (None, [P]),
                "dia_trainer_get_info": (ctypes.c_int, [P, ctypes.POINTER(_TrainerInfo)]),
                "dia_trainer_act": (ctypes.c_int, [P, fp, ctypes.c_size_t, fp, ctypes.c_size_t]),
                "dia_trainer_observe": (ctypes.c_int, [P, ctypes.c_size_t, dp, u8p, u8p, fp, ctypes.c_size_t,
                                                       ctypes.POINTER(_ObserveExtras)]),
                "dia_trainer_update": (ctypes.c_int, [P, ctypes.POINTER(_TrainerMetrics)]),
                "dia_trainer_snapshot": (ctypes.c_int, [P, ctypes.POINTER(P)]),
                "dia_trainer_save": (ctypes.c_int, [P, ctypes.c_char_p]),
            }
            for name, (restype, argtypes) in sigs.items():
                fn = getattr(lib, name)
                fn.restype = restype
                fn.argtypes = argtypes
            _train_lib, _train_lib_path = lib, path
            return lib
        raise OSError("dia: cannot load libdia_train.so (set DIA_TRAIN_LIBRARY to its path); tried:\n  "
                      + "\n  ".join(errors))


def train_library_path() -> str:
    """Path of the loaded libdia_train.so (loads it if needed)."""
    _load_train_library()
    return _train_lib_path


def _check_train(status: int) -> None:
    if status != Status.OK:
        msg = _train_lib.dia_trainer_last_error_message()
        raise DiaError(status, msg.decode("utf-8", "replace") if msg else "")


@dataclasses.dataclass(frozen=True)
class TrainerInfo:
    """dia_trainer_info: shapes, the run's length and where the trainer is."""

    n_envs: int
    obs_dim: int
    cond_steps: int
    action_dim: int
    horizon_steps: int
    act_steps: int
    n_steps: int
    n_train_itr: int
    iteration: int
    decision: int
    expects: str   # "act", "observe", "update" or "done"
    failed: bool


class Trainer(_Owned):
    """DPPO / DIA fine-tuning on your own environments (include/dia_train.h).

    One iteration is info.n_steps decisions of ``actions = act(obs)`` (obs of shape
    (n_envs, obs_dim); actions (n_envs, horizon_steps, action_dim): execute the first
    act_steps rows of each env's chunk, stop at the episode's end) then
    ``observe(rewards, terminated, truncated, next_obs)`` (rewards summed over the executed
    steps; next_obs the reset obs of an env whose episode ended), then ``update()``, which
    returns the iteration's metrics as a dict. The chunk semantics, errors and threading are
    those of dia_train.h: a refused call (DiaError) changes nothing; one Trainer is used by
    one thread at a time.

    base_policy: a path to a .dia or an open dia.Policy. run_dir: where to write metrics,
    checkpoints and config.yaml as `dia finetune` does (None: nothing is written)."""

    def __init__(self, config_yaml: str, base_policy, n_envs: int,
                 run_dir: Optional[Union[str, os.PathLike]] = None, _handle=None):
        self._handle = None
        self._lib = _load_train_library()
        if _handle is None:
            n_envs = _int_in("n_envs", n_envs, 1, _INT32_MAX)
            params = self._lib.dia_trainer_default_params()
            keep = os.fsencode(run_dir) if run_dir is not None else None
            params.run_dir = keep
            path, policy_handle = None, None
            if isinstance(base_policy, Policy):
                policy_handle = base_policy._acquire()  # only read during the call
            else:
                path = os.fsencode(base_policy)
            handle = ctypes.c_void_p()
            try:
                _check_train(self._lib.dia_trainer_create(config_yaml.encode("utf-8"), path, policy_handle,
                                                          n_envs, ctypes.byref(params), ctypes.byref(handle)))
            finally:
                if policy_handle is not None:
                    base_policy._release()
            _handle = handle
        self._handle = _handle
        i = self.info
        self._obs_size = i.cond_steps * i.obs_dim
        self._action_shape = (i.n_envs, i.horizon_steps, i.action_dim)
        self._u8 = ctypes.POINTER(ctypes.c_uint8)
        self._i32 = ctypes.POINTER(ctypes.c_int32)
        self._dp = ctypes.POINTER(ctypes.c_double)

    @classmethod
    def resume(cls, run_dir: Union[str, os.PathLike]) -> "Trainer":
        """Continues the run in run_dir (written by a Trainer with a run_dir) exactly."""
        lib = _load_train_library()
        handle = ctypes.c_void_p()
        _check_train(lib.dia_trainer_resume(os.fsencode(run_dir), ctypes.byref(handle)))
        return cls(None, None, 1, _handle=handle)

    def close(self) -> None:
        if getattr(self, "_handle", None):
            self._lib.dia_trainer_free(self._handle)
            self._handle = None

    def _live(self):
        if not self._handle:
            raise ValueError("dia.Trainer is closed")
        return self._handle

    @property
    def info(self) -> TrainerInfo:
        c = _TrainerInfo()
        c.struct_size = ctypes.sizeof(_TrainerInfo)
        _check_train(self._lib.dia_trainer_get_info(self._live(), ctypes.byref(c)))
        return TrainerInfo(n_envs=c.n_envs, obs_dim=c.obs_dim, cond_steps=c.cond_steps,
                           action_dim=c.action_dim, horizon_steps=c.horizon_steps,
                           act_steps=c.act_steps, n_steps=c.n_steps, n_train_itr=c.n_train_itr,
                           iteration=c.iteration, decision=c.decision,
                           expects=("act", "observe", "update", "done")[c.expects],
                           failed=bool(c.failed))

    def act(self, obs) -> np.ndarray:
        """obs (n_envs, cond_steps*obs_dim), raw units -> actions (n_envs, horizon_steps,
        action_dim), raw units, from the exploring sampler (chains recorded)."""
        o = _floats(obs)
        actions = np.empty(self._action_shape, dtype=np.float32)
        _check_train(self._lib.dia_trainer_act(self._live(), _ptr(o), o.size, _ptr(actions), actions.size))
        return actions

    def observe(self, rewards, terminated, truncated, next_obs, final_obs=None,
                steps_executed=None, success_step=None) -> None:
        """The outcome of the chunks of the last act(): rewards (n_envs,) summed over the
        executed steps, terminated / truncated (n_envs,) booleans, next_obs (n_envs,
        obs_size) (the first obs of the new episode where one ended); optional final_obs
        (n_envs, obs_size) (the ended episode's last obs; train.bootstrap_truncated needs
        it), steps_executed (n_envs,) ints in [1, act_steps], success_step (n_envs,) ints
        (-1 = no success in this chunk)."""
        n = self._action_shape[0]
        r = np.ascontiguousarray(rewards, dtype=np.float64).reshape(-1)
        te = np.ascontiguousarray(np.asarray(terminated).reshape(-1) != 0, dtype=np.uint8)
        tr = np.ascontiguousarray(np.asarray(truncated).reshape(-1) != 0, dtype=np.uint8)
        if r.size != n or te.size != n or tr.size != n:
            raise DiaError(Status.SIZE_MISMATCH, f"observe: rewards, terminated and truncated need {n} "
                           f"entries each, got {r.size}, {te.size}, {tr.size}")
        o = _floats(next_obs)
        keep = []
        ex = _ObserveExtras()
        ex.struct_size = ctypes.sizeof(_ObserveExtras)
        if final_obs is not None:
            f = _floats(final_obs)
            keep.append(f)
            ex.final_obs, ex.final_obs_len = _ptr(f), f.size
        for name, value in (("steps_executed", steps_executed), ("success_step", success_step)):
            if value is not None:
                a = np.ascontiguousarray(value, dtype=np.int32).reshape(-1)
                if a.size != n:
                    raise DiaError(Status.SIZE_MISMATCH, f"observe: {name} needs {n} entries, got {a.size}")
                keep.append(a)
                setattr(ex, name, a.ctypes.data_as(self._i32))
        _check_train(self._lib.dia_trainer_observe(
            self._live(), n, r.ctypes.data_as(self._dp), te.ctypes.data_as(self._u8),
            tr.ctypes.data_as(self._u8), _ptr(o), o.size, ctypes.byref(ex)))

    def update(self) -> dict:
        """Advantages, PPO epochs and the DIA critics on this iteration's decisions; returns
        the iteration's metrics row (metrics.csv's columns) as a dict."""
        m = _TrainerMetrics()
        m.struct_size = ctypes.sizeof(_TrainerMetrics)
        _check_train(self._lib.dia_trainer_update(self._live(), ctypes.byref(m)))
        return {name: getattr(m, name) for name, _ in _TrainerMetrics._fields_
                if name not in ("struct_size", "reserved0")}

    def snapshot(self) -> Policy:
        """The policy as it is now, a dia.Policy independent of this trainer."""
        handle = ctypes.c_void_p()
        _check_train(self._lib.dia_trainer_snapshot(self._live(), ctypes.byref(handle)))
        return Policy(handle)

    def save(self, path: Union[str, os.PathLike]) -> None:
        """Writes the current .dia (actor and critics) to path atomically."""
        _check_train(self._lib.dia_trainer_save(self._live(), os.fsencode(path)))
