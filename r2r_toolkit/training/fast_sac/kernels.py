"""The fast SAC's C kernels (``elu_kernel.c``, ``sac_kernels.c``), built on first use with the system C compiler.

Eager PyTorch evaluates the manual engine's ELU as five passes over memory (cast, clamp, exp,
subtract, maximum, and a cast back in bf16); ``elu_kernel.c`` does it in one, in place, and the
ELU backward with the bias gradient in one more. ``sac_kernels.c`` replaces the chains of small
tensor ops between the MLP passes (inputs, squashed-Gaussian head, target, losses, the critics'
width-1 output layer, Polyak) with one call each. The shared library is compiled once per
machine (``$CC`` or ``cc``, ``-O3 -march=$R2R_KERNEL_MARCH``, default ``native``: the fastest
code for the CPU at hand; ``R2R_KERNEL_MARCH=x86-64-v3`` builds for AVX2 + FMA only, the code an
AMD or older Intel CPU runs, on any x86 machine) into ``$R2R_KERNEL_CACHE`` (default
``~/.cache/r2r_toolkit/kernels``), named by a hash of the sources, the flags and the machine,
written atomically, and loaded with :mod:`ctypes`. Where there is no compiler the engine falls
back to the eager ops (``algo.elu_kernel=auto``) or stops with an error (``algo.elu_kernel=c``).

A second library, ``amx_kernels.c`` (:func:`load_amx`), holds the bf16 layers on Intel AMX: built
the same way with ``-mamx-tile -mamx-bf16`` and used only where the CPU reports AMX-BF16 and the
OS grants the tile state; each of its calls gives the bits of the ``torch.bmm`` (+ C kernel) it
replaces. ``elu_avx512.h``, included by both, is the ELU on 16 lanes where AVX-512 is there.

The kernel's exp is Cephes' ``expf``; its fp32 results differ from the eager kernel's by at most
one ulp, and in bf16 the rounded results are the same (``tests/test_fast_sac.py``). The bias is
added in the same pass, in fp32 (the masters, not their bf16 copies), so the matmul before it
is a plain ``bmm``: ``baddbmm`` first copies the broadcast bias into its whole output. The
wrappers below check every layout they pass on, so a wrong one is an error, not wrong numbers.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path
from typing import Optional

import torch

from r2r_toolkit.cpu import cpu_info

SOURCES = (Path(__file__).with_name("elu_kernel.c"), Path(__file__).with_name("sac_kernels.c"))
HEADERS = (Path(__file__).with_name("elu_avx512.h"), Path(__file__).with_name("bf16.h"))  # included by the sources: part of the build's hash
def kernel_march() -> str:
    """The ``-march`` the kernels are built for: ``$R2R_KERNEL_MARCH`` (default ``native``)."""
    march = os.environ.get("R2R_KERNEL_MARCH", "native").strip() or "native"
    if not all(c.isalnum() or c in "-_." for c in march):
        raise KernelBuildError(f"R2R_KERNEL_MARCH={march!r}: must be a gcc -march value such as native or x86-64-v3")
    return march


class KernelBuildError(RuntimeError):
    """The C kernel was asked for (``elu_kernel=c``) but could not be built or loaded."""


FLAGS = ("-O3", f"-march={kernel_march()}", "-fno-math-errno", "-fno-trapping-math", "-mprefer-vector-width=512",
         "-shared", "-fPIC")
_P, _I64, _I, _F = ctypes.c_void_p, ctypes.c_int64, ctypes.c_int, ctypes.c_float
# argument types of every exported function (all return void)
SIGNATURES = {
    "bias_elu_f32": [_P, _P, _I64, _I64, _I64],
    "bias_elu_bf16": [_P, _P, _I64, _I64, _I64],
    "elu_backward_f32": [_P, _P, _I64, _P, _I64, _I64, _I64],
    "elu_backward_bf16": [_P, _P, _I64, _P, _I64, _I64, _I64],
    "cast_f32_to_bf16": [_P, _P, _I64],
    "cast_bf16_to_f32": [_P, _P, _I64],
    "squashed_gaussian_fwd": [_P, _I64, _P, _I64, _I64, _I64, _I64, _P, _P, _P, _P, _P],
    "squashed_gaussian_bwd": [_P, _P, _P, _I64, _P, _P, _I, _I64, _P, _I64, _I64, _I64, _P],
    "critic_input": [_P, _I64, _P, _I64, _I64, _I64, _I64, _I64, _P, _I],
    "actor_input": [_P, _P, _I64, _I64, _I64, _P, _I],
    "sac_target": [_P, _P, _P, _P, _P, _F, _I64, _I64, _P],
    "critic_loss_grad": [_P, _P, _I64, _I64, _P, _P],
    "actor_loss_grad": [_P, _P, _P, _I64, _I64, _P, _P],
    "dense_forward": [_P, _I, _I64, _P, _P, _I64, _I64, _I64, _I64, _P],
    "dense_elu_backward": [_P, _I, _I64, _P, _P, _I64, _I64, _I64, _I64, _P, _P, _P, _P],
    "polyak_cast": [_P, _P, _F, _P, _I64],
    "adam_step": [_I64, _P, _P, _P, _P, _P, _P, _P, _F, _F, _F, _F, _F, _F, _P, _P, _F, _I64],
}
CHOICES = ("auto", "c", "eager")

AMX_SOURCES = (Path(__file__).with_name("amx_kernels.c"),)
AMX_FLAGS = (*FLAGS, "-mamx-tile", "-mamx-bf16")
AMX_SIGNATURES = {
    "amx_available": [],
    "amx_pack": [_P, _I64, _I64, _I64, _P, _P],
    "amx_linear_elu": [_P, _I64, _P, _P, _I64, _I64, _I64, _I64, _P],
    "amx_linear_t_elu_bwd": [_P, _P, _P, _I64, _P, _I64, _I64, _I64, _I64, _P],
    "amx_weight_grad": [_P, _I64, _P, _I64, _I64, _I64, _I64, _P, _P],
    "amx_linear_out": [_P, _I64, _P, _P, _I64, _I64, _I64, _I64, _P],
    "amx_linear_t": [_P, _P, _I64, _I64, _I64, _I64, _P],
}
AMX_CHOICES = ("auto", "on", "off")
AMX_BLOCK = 32  # rows, K and N of an AMX layer must be multiples of this

_lib: Optional[ctypes.CDLL] = None
_tried = False
_error = ""
_amx: Optional[ctypes.CDLL] = None
_amx_tried = False
_amx_error = ""


def cache_dir() -> Path:
    return Path(os.environ.get("R2R_KERNEL_CACHE", Path.home() / ".cache" / "r2r_toolkit" / "kernels"))


def _compile(sources: tuple, flags: tuple, prefix: str) -> Path:
    """The shared library of ``sources`` built with ``flags`` (cached, written atomically)."""
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if not cc:
        raise KernelBuildError("no C compiler found (set CC, or use algo.elu_kernel=eager)")
    src = b"".join(f.read_bytes() for f in (*sources, *HEADERS))
    key = hashlib.sha256(src + " ".join((cc, *flags, platform.machine(), platform.node())).encode()).hexdigest()[:16]
    out = cache_dir() / f"{prefix}_{key}.so"
    if not out.is_file():
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(suffix=".so", dir=out.parent)
        os.close(fd)
        try:
            res = subprocess.run([cc, *flags, "-o", tmp, *map(str, sources), "-lm"], capture_output=True, text=True)
            if res.returncode != 0:
                raise KernelBuildError(f"{cc} failed: {res.stderr.strip().splitlines()[-1:] or res.returncode}")
            os.replace(tmp, out)  # atomic: a concurrent build sees the old state or the whole file
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    return out


def _build() -> ctypes.CDLL:
    lib = ctypes.CDLL(str(_compile(SOURCES, FLAGS, "sac")))
    for name, argtypes in SIGNATURES.items():
        getattr(lib, name).argtypes = argtypes
        getattr(lib, name).restype = ctypes.c_int if name.startswith("dense_") else None
    return lib


def load(required: bool = False) -> Optional[ctypes.CDLL]:
    """The built library, or ``None`` where it cannot be built (then a warning, once).

    Parameters
    ----------
    required : bool
        Raise :class:`KernelBuildError` instead of returning ``None``.
    """
    global _lib, _tried, _error
    if not _tried:
        _tried = True
        try:
            _lib = _build()
        except (KernelBuildError, OSError) as err:
            _error = str(err)
            warnings.warn(f"fast SAC: fused ELU kernel unavailable ({_error}); using eager ops", stacklevel=2)
    if _lib is None and required:
        raise KernelBuildError(f"algo.elu_kernel=c: the C kernel is unavailable: {_error}")
    return _lib


def cpu_has_amx_bf16() -> bool:
    """Whether the CPU advertises AMX-BF16 tiles (``amx_bf16`` in /proc/cpuinfo; False elsewhere).

    ``algo.bf16=auto`` trains in bf16 only there: measured on a 2-core Xeon with AVX-512 and no
    AMX, bf16 ran at 0.64x SB3 against 2.16x in fp32; with AMX it is the faster one (docs/fast_sac.md).
    """
    return "amx_bf16" in cpu_info()[1]


def load_amx(required: bool = False) -> Optional[ctypes.CDLL]:
    """The AMX library (``amx_kernels.c``), or ``None`` where the CPU lacks AMX-BF16, the OS does
    not grant the tile state, or it cannot be built (``algo.amx=auto`` then keeps ``torch.bmm``).

    Parameters
    ----------
    required : bool
        Raise :class:`KernelBuildError` instead of returning ``None`` (``algo.amx=on``).
    """
    global _amx, _amx_tried, _amx_error
    if not _amx_tried:
        _amx_tried = True
        try:
            lib = ctypes.CDLL(str(_compile(AMX_SOURCES, AMX_FLAGS, "amx")))
            for name, argtypes in AMX_SIGNATURES.items():
                getattr(lib, name).argtypes = argtypes
                getattr(lib, name).restype = ctypes.c_int if name == "amx_available" else None
            if lib.amx_available() == 1:
                _amx = lib
            else:
                _amx_error = "this CPU or OS offers no AMX-BF16 tiles"
        except (KernelBuildError, OSError) as err:
            _amx_error = str(err)
    if _amx is None and required:
        raise KernelBuildError(f"algo.amx=on: the AMX kernels are unavailable: {_amx_error}")
    return _amx


def bias_elu_(lib: ctypes.CDLL, z: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    """``z <- elu(z + bias)`` in place; returns ``z``.

    Parameters
    ----------
    z : torch.Tensor
        (G, R, C) contiguous CPU tensor, float32 or bfloat16 (a layer's ``x W``).
    bias : torch.Tensor
        (G, 1, C) or (G, C) contiguous float32 (added in fp32 before the ELU).
    """
    if z.dim() != 3 or not z.is_contiguous() or not z.is_cpu:
        raise ValueError(f"bias_elu_: z must be a contiguous (G, R, C) CPU tensor, got {tuple(z.shape)}")
    G, R, C = z.shape
    if bias.dtype != torch.float32 or not bias.is_contiguous() or bias.numel() != G * C:
        raise ValueError(f"bias_elu_: bias must be contiguous float32 with G * C = {G * C} values")
    if z.dtype == torch.float32:
        lib.bias_elu_f32(z.data_ptr(), bias.data_ptr(), G, R, C)
    elif z.dtype == torch.bfloat16:
        lib.bias_elu_bf16(z.data_ptr(), bias.data_ptr(), G, R, C)
    else:
        raise ValueError(f"bias_elu_: dtype {z.dtype} not float32/bfloat16")
    return z


def copy_cast_(lib: ctypes.CDLL, dst: torch.Tensor, src: torch.Tensor) -> torch.Tensor:
    """``dst.copy_(src)`` between contiguous fp32 and bf16 CPU tensors of one size (bf16:
    round to nearest even, as torch); returns ``dst``."""
    if (src.numel() != dst.numel() or not src.is_contiguous() or not dst.is_contiguous()
            or not src.is_cpu or not dst.is_cpu):
        raise ValueError("copy_cast_: needs contiguous CPU tensors of one size")
    if src.dtype == torch.float32 and dst.dtype == torch.bfloat16:
        lib.cast_f32_to_bf16(src.data_ptr(), dst.data_ptr(), src.numel())
    elif src.dtype == torch.bfloat16 and dst.dtype == torch.float32:
        lib.cast_bf16_to_f32(src.data_ptr(), dst.data_ptr(), src.numel())
    else:
        raise ValueError(f"copy_cast_: {src.dtype} -> {dst.dtype} not float32 <-> bfloat16")
    return dst


def elu_backward_(lib: ctypes.CDLL, g: torch.Tensor, h: torch.Tensor, bias_grad: bool = True,
                  out: Optional[torch.Tensor] = None) -> tuple[torch.Tensor, Optional[torch.Tensor]]:
    """``dL/dz`` from ``dL/dh = g`` and the ELU output ``h``, in place on ``g``, and the bias gradient.

    Parameters
    ----------
    g : torch.Tensor
        (G, R, C) contiguous fp32 or bf16; overwritten with ``g * (h > 0 ? 1 : h + 1)``.
    h : torch.Tensor
        (G, R, C) of ``g``'s dtype, rows contiguous (e.g. the first R rows of a longer tape).
    bias_grad : bool
        Also return ``sum over R`` of the new ``g`` as (G, 1, C) fp32.
    out : torch.Tensor, optional
        Contiguous fp32 (G, 1, C) to write that sum into (implies ``bias_grad``).
    """
    G, R, C = g.shape
    hs = h.stride()
    if (not g.is_contiguous() or h.shape != g.shape or h.dtype != g.dtype or hs[2] != 1
            or hs[1] != C or not g.is_cpu or not h.is_cpu):
        raise ValueError("elu_backward_: g contiguous, h of g's shape and dtype with contiguous rows")
    if out is not None:
        _check(out, torch.float32, G * C, "elu_backward_: out")
    gb = out if out is not None else (torch.empty((G, 1, C), dtype=torch.float32) if bias_grad else None)
    fn = {torch.float32: lib.elu_backward_f32, torch.bfloat16: lib.elu_backward_bf16}.get(g.dtype)
    if fn is None:
        raise ValueError(f"elu_backward_: dtype {g.dtype} not float32/bfloat16")
    fn(g.data_ptr(), h.data_ptr(), hs[0], None if gb is None else gb.data_ptr(), G, R, C)
    return g, gb


# ---------------------------------------------------------------------------------------------
# The small SAC steps (sac_kernels.c). Callers pass the layouts documented there; these wrappers
# check them, so a wrong layout is an error, not wrong numbers.

def _check(t: torch.Tensor, dtype: Optional[torch.dtype], numel: int, what: str) -> None:
    if t.numel() != numel or (dtype is not None and t.dtype != dtype) or not t.is_contiguous() or not t.is_cpu:
        raise ValueError(f"{what}: needs a contiguous CPU {dtype or 'fp32/bf16'} tensor of {numel} values, "
                         f"got {t.dtype} {tuple(t.shape)}")


def _group_stride(t: torch.Tensor, what: str, width: Optional[int] = None, fp32: bool = True) -> int:
    """The group stride of a CPU (G, R, C) tensor whose rows are contiguous (e.g. the first rows
    of a tape), checking C == ``width`` where given and the dtype fp32 where ``fp32``."""
    st = t.stride()
    C = t.shape[-1] if len(st) == 3 else -1
    if (len(st) != 3 or (width is not None and C != width) or st[2] != 1 or st[1] != C
            or not t.is_cpu or (fp32 and t.dtype != torch.float32)):
        raise ValueError(f"{what}: needs a CPU {'fp32 ' if fp32 else ''}(G, R, {width or 'C'}) tensor with "
                         f"contiguous rows, got {t.dtype} {tuple(t.shape)}")
    return st[0]


def _ptr(t: Optional[torch.Tensor]) -> Optional[int]:
    return None if t is None else t.data_ptr()


def _is_bf16(t: torch.Tensor, what: str) -> int:
    if t.dtype not in (torch.float32, torch.bfloat16):
        raise ValueError(f"{what}: dtype {t.dtype} not float32/bfloat16")
    return int(t.dtype == torch.bfloat16)


def squashed_gaussian(lib: ctypes.CDLL, out: torch.Tensor, eps: torch.Tensor, n_act: int, tape: bool):
    """SB3's tanh-squashed Gaussian on the actor output ``out`` (G, R, 2A) with noise ``eps`` (G, R, A).

    Returns ``(action, log_prob, std, in_range, lp_mean)``; the last three are ``None`` unless ``tape``.
    """
    G, R = out.shape[0], out.shape[1]
    out_gs, eps_gs = _group_stride(out, "squashed_gaussian: out", 2 * n_act), \
        _group_stride(eps, "squashed_gaussian: eps", n_act)
    if eps.shape[:2] != (G, R):
        raise ValueError(f"squashed_gaussian: eps {tuple(eps.shape)} for out {tuple(out.shape)}")
    action, log_prob = torch.empty(G, R, n_act), torch.empty(G, R)
    std = in_range = lp_mean = None
    if tape:
        std, in_range, lp_mean = torch.empty(G, R, n_act), torch.empty(G, R, n_act), torch.empty(G)
    lib.squashed_gaussian_fwd(out.data_ptr(), out_gs, eps.data_ptr(), eps_gs, G, R, n_act, action.data_ptr(),
                              log_prob.data_ptr(), _ptr(std), _ptr(in_range), _ptr(lp_mean))
    return action, log_prob, std, in_range, lp_mean


def squashed_gaussian_backward(lib: ctypes.CDLL, action: torch.Tensor, std: torch.Tensor, eps: torch.Tensor,
                               in_range: torch.Tensor, g_x: torch.Tensor, g_log_prob: torch.Tensor) -> torch.Tensor:
    """``dL/d out`` (G, R, 2A) fp32; ``g_x`` (2G, R, D) is the critics' input gradient (its last
    A columns, summed over the two critics, are dL/d action) and ``g_log_prob`` (G,) dL/d log_prob."""
    G, R, A = action.shape
    for t, name in ((action, "action"), (std, "std"), (in_range, "in_range")):
        _check(t, torch.float32, G * R * A, f"squashed_gaussian_backward: {name}")
    eps_gs = _group_stride(eps, "squashed_gaussian_backward: eps", A)
    D = g_x.shape[-1]
    _check(g_x, None, 2 * G * R * D, "squashed_gaussian_backward: g_x")
    _check(g_log_prob, torch.float32, G, "squashed_gaussian_backward: g_log_prob")
    g_out = torch.empty(G, R, 2 * A)
    lib.squashed_gaussian_bwd(action.data_ptr(), std.data_ptr(), eps.data_ptr(), eps_gs, in_range.data_ptr(),
                              g_x.data_ptr(), _is_bf16(g_x, "g_x"), D, g_log_prob.data_ptr(), G, R, A,
                              g_out.data_ptr())
    return g_out


def critic_input(lib: ctypes.CDLL, obs: torch.Tensor, act: torch.Tensor, dtype: torch.dtype) -> torch.Tensor:
    """``concat(obs, act)`` for both critics of each run: (2G, R, D + A) in ``dtype``."""
    G, R, D = obs.shape
    A = act.shape[2]
    obs_gs, act_gs = _group_stride(obs, "critic_input: obs", D), _group_stride(act, "critic_input: act", A)
    dst = torch.empty(2 * G, R, D + A, dtype=dtype)
    lib.critic_input(obs.data_ptr(), obs_gs, act.data_ptr(), act_gs, G, R, D, A, dst.data_ptr(),
                     _is_bf16(dst, "critic_input"))
    return dst


def actor_input(lib: ctypes.CDLL, obs: torch.Tensor, next_obs: torch.Tensor, dtype: torch.dtype) -> torch.Tensor:
    """``obs`` and ``next_obs`` (G, R, D) stacked along rows: (G, 2R, D) in ``dtype``."""
    G, R, D = obs.shape
    _check(obs, torch.float32, G * R * D, "actor_input: obs")
    _check(next_obs, torch.float32, G * R * D, "actor_input: next_obs")
    dst = torch.empty(G, 2 * R, D, dtype=dtype)
    lib.actor_input(obs.data_ptr(), next_obs.data_ptr(), G, R, D, dst.data_ptr(), _is_bf16(dst, "actor_input"))
    return dst


def sac_target(lib: ctypes.CDLL, next_q: torch.Tensor, next_log_prob: torch.Tensor, alpha: torch.Tensor,
               reward: torch.Tensor, done: torch.Tensor, gamma: float) -> torch.Tensor:
    """``r + (1 - done) gamma (min_c Q'_c - alpha log_prob)``: next_q (2G, R, 1), the rest (G, R), alpha (G,)."""
    G, R = reward.shape
    _check(next_q, torch.float32, 2 * G * R, "sac_target: next_q")
    for t, name in ((next_log_prob, "next_log_prob"), (reward, "reward"), (done, "done")):
        _check(t, torch.float32, G * R, f"sac_target: {name}")
    _check(alpha, torch.float32, G, "sac_target: alpha")
    target = torch.empty(G, R)
    lib.sac_target(next_q.data_ptr(), next_log_prob.data_ptr(), alpha.data_ptr(), reward.data_ptr(),
                   done.data_ptr(), float(gamma), G, R, target.data_ptr())
    return target


def critic_loss_grad(lib: ctypes.CDLL, q: torch.Tensor, target: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-run critic loss (G,) and its gradient (2G, R, 1) fp32 w.r.t. ``q`` (2G, R, 1)."""
    G, R = target.shape
    _check(q, torch.float32, 2 * G * R, "critic_loss_grad: q")
    _check(target, torch.float32, G * R, "critic_loss_grad: target")
    loss, gq = torch.empty(G), torch.empty(2 * G, R, 1)
    lib.critic_loss_grad(q.data_ptr(), target.data_ptr(), G, R, loss.data_ptr(), gq.data_ptr())
    return loss, gq


def actor_loss_grad(lib: ctypes.CDLL, q: torch.Tensor, log_prob: torch.Tensor, alpha: torch.Tensor
                    ) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-run actor loss (G,) and its gradient (2G, R, 1) fp32 w.r.t. the critics' ``q`` (2G, R, 1)."""
    G, R = log_prob.shape
    _check(q, torch.float32, 2 * G * R, "actor_loss_grad: q")
    _check(log_prob, torch.float32, G * R, "actor_loss_grad: log_prob")
    _check(alpha, torch.float32, G, "actor_loss_grad: alpha")
    loss, gq = torch.empty(G), torch.empty(2 * G, R, 1)
    lib.actor_loss_grad(q.data_ptr(), log_prob.data_ptr(), alpha.data_ptr(), G, R, loss.data_ptr(), gq.data_ptr())
    return loss, gq


DENSE_MAX_OUT = 16  # widest output layer the C dense kernels take (DENSE_MAX_N in sac_kernels.c)


def dense_forward(lib: ctypes.CDLL, h: torch.Tensor, w: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """A narrow output layer ``h w + b``: h (G, R, H) fp32/bf16, w (G, H, N) and b (G, 1, N) fp32
    with N <= :data:`DENSE_MAX_OUT` -> (G, R, N) fp32."""
    G, R, H = h.shape
    N = w.shape[-1]
    h_gs = _group_stride(h, "dense_forward: h", fp32=False)
    _check(w, torch.float32, G * H * N, "dense_forward: w")
    _check(b, torch.float32, G * N, "dense_forward: b")
    out = torch.empty(G, R, N)
    if lib.dense_forward(h.data_ptr(), _is_bf16(h, "h"), h_gs, w.data_ptr(), b.data_ptr(), G, R, H, N,
                         out.data_ptr()) != 0:
        raise ValueError(f"dense_forward: output width {N} > {DENSE_MAX_OUT}, or out of memory")
    return out


def dense_elu_backward(lib: ctypes.CDLL, h: torch.Tensor, w: torch.Tensor, grad_out: torch.Tensor,
                       grads_out: Optional[tuple] = None) -> torch.Tensor:
    """Backward of a narrow output layer and the ELU before it.

    Parameters
    ----------
    h : torch.Tensor
        (G, R, H) the ELU output (fp32 or bf16), rows contiguous.
    w : torch.Tensor
        (G, H, N) fp32 output weights.
    grad_out : torch.Tensor
        (G, R, N) fp32 dL/d out.
    grads_out : tuple of torch.Tensor, optional
        ``(gw (G, H, N), gb (G, 1, N), gb_hidden (G, 1, H))`` fp32 to write the output layer's and
        the hidden layer's bias gradients into; ``None``: no parameter gradients.

    Returns
    -------
    torch.Tensor
        dL/dz of the hidden layer, (G, R, H) in ``h``'s dtype.
    """
    G, R, H = h.shape
    N = w.shape[-1]
    h_gs = _group_stride(h, "dense_elu_backward: h", fp32=False)
    _check(w, torch.float32, G * H * N, "dense_elu_backward: w")
    _check(grad_out, torch.float32, G * R * N, "dense_elu_backward: grad_out")
    g_z = torch.empty(G, R, H, dtype=h.dtype)
    ptrs = [None, None, None]
    if grads_out is not None:
        for k, (t, n) in enumerate(zip(grads_out, (G * H * N, G * N, G * H), strict=True)):
            _check(t, torch.float32, n, "dense_elu_backward: grads_out")
            ptrs[k] = t.data_ptr()
    if lib.dense_elu_backward(h.data_ptr(), _is_bf16(h, "h"), h_gs, w.data_ptr(), grad_out.data_ptr(), G, R, H, N,
                              g_z.data_ptr(), *ptrs) != 0:
        raise ValueError(f"dense_elu_backward: output width {N} > {DENSE_MAX_OUT}, or out of memory")
    return g_z


def polyak_(lib: ctypes.CDLL, target: torch.Tensor, source: torch.Tensor, tau: float,
            copy: Optional[torch.Tensor] = None) -> None:
    """``target <- (1 - tau) target + tau source`` on flat fp32 buffers, and ``copy`` (bf16) of the result."""
    n = target.numel()
    _check(target, torch.float32, n, "polyak_: target")
    _check(source, torch.float32, n, "polyak_: source")
    if copy is not None:
        _check(copy, torch.bfloat16, n, "polyak_: copy")
    lib.polyak_cast(target.data_ptr(), source.data_ptr(), float(tau), None if copy is None else copy.data_ptr(), n)


# torch's fused CPU Adam (2.x) steps each tensor in vectors of 8 fp32 values and its last numel % 8
# one by one, rounding exp_avg_sq differently there; adam_step does the same (tests compare the bits)
_TORCH_VEC = 8


class AdamStep:
    """One C call per Adam step of a fixed list of fp32 parameter tensors (``adam_step``).

    The arithmetic is ``torch.optim.Adam``'s (no weight decay, no amsgrad); the state tensors
    (``exp_avg``, ``exp_avg_sq``) are the optimiser's own, so its ``state_dict`` stays valid.
    Where ``copies[k]`` is a bf16 tensor, parameter k's new values are also written into it in
    the same pass (the bf16 weight copies of the manual engine). Gradients are read from the
    tensors passed to :meth:`step`, fp32 or bf16.

    Parameters
    ----------
    lib : ctypes.CDLL
    params, exp_avgs, exp_avg_sqs : list of torch.Tensor
        Contiguous fp32, one of each per parameter.
    copies : list of (torch.Tensor or None)
        A contiguous bf16 tensor of each parameter's size, or None.
    targets : list of torch.Tensor, optional
        Contiguous fp32 Polyak targets, one per parameter: :meth:`step` with ``tau`` then also does
        ``target <- (1 - tau) target + tau param`` on the new parameters in the same pass, with the
        arithmetic of :func:`polyak_`.
    target_copies : list of (torch.Tensor or None), optional
        bf16 copies of the targets written in the same pass.
    """

    def __init__(self, lib: ctypes.CDLL, params: list, exp_avgs: list, exp_avg_sqs: list, copies: list,
                 targets: Optional[list] = None, target_copies: Optional[list] = None) -> None:
        n = len(params)
        if not (len(exp_avgs) == len(exp_avg_sqs) == len(copies) == n):
            raise ValueError("AdamStep: params, exp_avgs, exp_avg_sqs and copies need one entry per parameter")
        targets = targets or []
        target_copies = target_copies or [None] * len(targets)
        if targets and not (len(targets) == len(target_copies) == n):
            raise ValueError("AdamStep: targets and target_copies need one entry per parameter")
        for k, p in enumerate(params):
            for t, name in ((p, "param"), (exp_avgs[k], "exp_avg"), (exp_avg_sqs[k], "exp_avg_sq"),
                            *(((targets[k], "target"),) if targets else ())):
                _check(t, torch.float32, p.numel(), f"AdamStep: {name} {k}")
            for c, name in ((copies[k], "copy"), (target_copies[k] if targets else None, "target copy")):
                if c is not None:
                    _check(c, torch.bfloat16, p.numel(), f"AdamStep: {name} {k}")
        self.lib, self.n, self._numels = lib, n, [p.numel() for p in params]
        self._keep = (params, exp_avgs, exp_avg_sqs, copies, targets, target_copies)  # the pointers stay valid
        ptrs = lambda ts: (ctypes.c_void_p * n)(*[None if t is None else t.data_ptr() for t in ts])  # noqa: E731
        self._p, self._m, self._v, self._c = ptrs(params), ptrs(exp_avgs), ptrs(exp_avg_sqs), ptrs(copies)
        self._t = ptrs(targets) if targets else None
        self._tc = ptrs(target_copies) if targets else None
        self.has_targets = bool(targets)
        self._numel = (ctypes.c_int64 * n)(*self._numels)
        self._grads: Optional[tuple] = None

    def step(self, grads: list, lr: float, beta1: float, beta2: float, eps: float, step: int,
             tau: float = 0.0) -> None:
        """Adam step number ``step`` (1, 2, ...) with gradients ``grads`` (fp32 or bf16, contiguous);
        with targets, their Polyak step with factor ``tau`` after it."""
        key = tuple((g.data_ptr(), g.dtype, g.numel()) for g in grads)
        if self._grads is None or self._grads[0] != key:
            if len(grads) != self.n:
                raise ValueError(f"AdamStep: grads has {len(grads)} tensors, the parameters are {self.n}")
            for k, g in enumerate(grads):
                _check(g, None, self._numels[k], f"AdamStep: grad {k}")
            flags = (ctypes.c_int32 * self.n)(*[_is_bf16(g, "AdamStep: grad") for g in grads])
            self._grads = (key, (ctypes.c_void_p * self.n)(*[g.data_ptr() for g in grads]), flags, list(grads))
        _, g_ptrs, flags, _ = self._grads
        step_size = lr / (1.0 - beta1 ** step)
        bc2_sqrt = (1.0 - beta2 ** step) ** 0.5
        self.lib.adam_step(self.n, self._p, g_ptrs, flags, self._m, self._v, self._c, self._numel,
                           1.0 - beta1, beta2, 1.0 - beta2, step_size, bc2_sqrt, eps, self._t, self._tc, float(tau),
                           _TORCH_VEC)


# ---------------------------------------------------------------------------------------------
# AMX layers (amx_kernels.c): bit for bit torch.bmm + bias_elu_ / elu_backward_ in bf16.

def _out(out: Optional[torch.Tensor], shape: tuple, dtype: torch.dtype, what: str) -> torch.Tensor:
    """``out`` where given (checked: contiguous, ``shape``, ``dtype``), else a new tensor."""
    if out is None:
        return torch.empty(shape, dtype=dtype)
    if tuple(out.shape) != tuple(shape) or out.dtype != dtype or not out.is_contiguous() or not out.is_cpu:
        raise ValueError(f"{what}: out must be a contiguous CPU {dtype} tensor of shape {tuple(shape)}, "
                         f"got {out.dtype} {tuple(out.shape)}")
    return out


def _amx_shape_ok(a: int, b: int = AMX_BLOCK, c: int = AMX_BLOCK) -> bool:
    """Whether each of up to three sizes is a positive multiple of :data:`AMX_BLOCK`."""
    return a > 0 and b > 0 and c > 0 and not (a % AMX_BLOCK or b % AMX_BLOCK or c % AMX_BLOCK)


def amx_packed_size(k: int, n: int) -> int:
    """bf16 values per group of W (k, n) packed by :func:`amx_pack` (both sizes padded to multiples of 32)."""
    return -(-k // AMX_BLOCK) * AMX_BLOCK * (-(-n // AMX_BLOCK) * AMX_BLOCK)


def amx_pack(lib: ctypes.CDLL, w: torch.Tensor, wv: Optional[torch.Tensor], wtv: Optional[torch.Tensor]) -> None:
    """Pack the bf16 weights ``w`` (G, K, N) for ``x W`` (``wv``: :func:`amx_linear_elu`,
    :func:`amx_linear_out`) and for ``g W^T`` (``wtv``: :func:`amx_linear_t_elu_bwd`,
    :func:`amx_linear_t`), each G x :func:`amx_packed_size` bf16 values or ``None``."""
    G, K, N = w.shape
    _check(w, torch.bfloat16, G * K * N, "amx_pack: w")
    for t in (wv, wtv):
        if t is not None:
            _check(t, torch.bfloat16, G * amx_packed_size(K, N), "amx_pack: packed")
    lib.amx_pack(w.data_ptr(), G, K, N, _ptr(wv), _ptr(wtv))


def _amx_forward(fn, x: torch.Tensor, wv: torch.Tensor, bias: torch.Tensor, bias_dtype: torch.dtype,
                 out_dtype: torch.dtype, out: Optional[torch.Tensor], what: str, any_k: bool) -> torch.Tensor:
    """Check and run one of the AMX forward calls ``fn(x, x_gs, wv, bias, G, R, K, N, out)``."""
    G, R, K = x.shape
    N = bias.shape[-1]
    x_gs = _group_stride(x, f"{what}: x", K, fp32=False)
    if x.dtype != torch.bfloat16 or not _amx_shape_ok(R, N if any_k else K):
        need = f"R={R}, N={N}" if any_k else f"R={R}, K={K}"
        raise ValueError(f"{what}: x must be bf16 with {need} multiples of {AMX_BLOCK}")
    _check(wv, torch.bfloat16, G * amx_packed_size(K, N), f"{what}: wv")
    _check(bias, bias_dtype, G * N, f"{what}: bias")
    out = _out(out, (G, R, N), out_dtype, what)
    fn(x.data_ptr(), x_gs, wv.data_ptr(), bias.data_ptr(), G, R, K, N, out.data_ptr())
    return out


def amx_linear_elu(lib: ctypes.CDLL, x: torch.Tensor, wv: torch.Tensor, bias: torch.Tensor,
                   out: Optional[torch.Tensor] = None) -> torch.Tensor:
    """``elu(x W + b)`` in bf16 (rounded as ``bias_elu_(torch.bmm(x, W), b)``): x (G, R, K) bf16
    with contiguous rows (any K), ``wv`` W packed by :func:`amx_pack`, bias (G, 1, N) fp32 -> (G, R, N) bf16."""
    return _amx_forward(lib.amx_linear_elu, x, wv, bias, torch.float32, torch.bfloat16, out, "amx_linear_elu",
                        any_k=True)


def amx_linear_t_elu_bwd(lib: ctypes.CDLL, g: torch.Tensor, wtv: torch.Tensor, h: torch.Tensor,
                         bias_grad: Optional[torch.Tensor] = None, out: Optional[torch.Tensor] = None) -> torch.Tensor:
    """``dL/dz`` of the layer below from ``g = dL/dz`` of this one: ``(g W^T) * elu'(h)`` in bf16
    (rounded as ``elu_backward_(torch.bmm(g, W^T), h)``), and its row sums into ``bias_grad``.

    Parameters
    ----------
    g : torch.Tensor
        (G, R, N) contiguous bf16.
    wtv : torch.Tensor
        W (G, K, N) packed by :func:`amx_pack` for ``W^T``.
    h : torch.Tensor
        (G, R, K) bf16 ELU output of the layer below, rows contiguous.
    bias_grad : torch.Tensor, optional
        Contiguous fp32 (G, 1, K) the bias gradient of the layer below is written into.
    """
    G, R, N = g.shape
    K = h.shape[-1]
    _check(g, torch.bfloat16, G * R * N, "amx_linear_t_elu_bwd: g")
    h_gs = _group_stride(h, "amx_linear_t_elu_bwd: h", K, fp32=False)
    if h.dtype != torch.bfloat16 or h.shape[:2] != (G, R) or not _amx_shape_ok(R, K, N):
        raise ValueError(f"amx_linear_t_elu_bwd: h must be bf16 (G, R, K) with R={R}, K={K}, N={N} "
                         f"multiples of {AMX_BLOCK}")
    _check(wtv, torch.bfloat16, G * amx_packed_size(K, N), "amx_linear_t_elu_bwd: wtv")
    if bias_grad is not None:
        _check(bias_grad, torch.float32, G * K, "amx_linear_t_elu_bwd: bias_grad")
    out = _out(out, (G, R, K), torch.bfloat16, "amx_linear_t_elu_bwd")
    lib.amx_linear_t_elu_bwd(g.data_ptr(), wtv.data_ptr(), h.data_ptr(), h_gs, _ptr(bias_grad), G, R, N, K,
                             out.data_ptr())
    return out


def amx_scratch_size(rows: int, k: int, n: int) -> int:
    """bf16 values of scratch :func:`amx_weight_grad` needs for ``rows`` x ``k`` inputs, width ``n``."""
    kp = -(-k // AMX_BLOCK) * AMX_BLOCK
    return 2 * kp * rows + rows * n


def amx_weight_grad(lib: ctypes.CDLL, x: torch.Tensor, g: torch.Tensor, out: torch.Tensor,
                    scratch: torch.Tensor) -> torch.Tensor:
    """``out <- x^T g`` in bf16 (rounded as ``torch.bmm(x.transpose(1, 2), g)``): x (G, R, K) bf16
    with contiguous rows (any K), g (G, R, N) contiguous bf16, out (G, K, N) contiguous bf16;
    ``scratch`` a bf16 buffer of at least :func:`amx_scratch_size` values. Returns ``out``."""
    G, R, K = x.shape
    N = g.shape[-1]
    x_gs = _group_stride(x, "amx_weight_grad: x", K, fp32=False)
    if x.dtype != torch.bfloat16 or not _amx_shape_ok(R, N):
        raise ValueError(f"amx_weight_grad: x must be bf16 with R={R}, N={N} multiples of {AMX_BLOCK}")
    _check(g, torch.bfloat16, G * R * N, "amx_weight_grad: g")
    _check(out, torch.bfloat16, G * K * N, "amx_weight_grad: out")
    if scratch.dtype != torch.bfloat16 or not scratch.is_contiguous() or scratch.numel() < amx_scratch_size(R, K, N):
        raise ValueError(f"amx_weight_grad: scratch needs {amx_scratch_size(R, K, N)} contiguous bf16 values")
    lib.amx_weight_grad(x.data_ptr(), x_gs, g.data_ptr(), G, R, K, N, scratch.data_ptr(), out.data_ptr())
    return out


def amx_linear_out(lib: ctypes.CDLL, x: torch.Tensor, wv: torch.Tensor, bias: torch.Tensor,
                   out: Optional[torch.Tensor] = None) -> torch.Tensor:
    """An output layer ``x W + b`` rounded to bf16 once (``torch.baddbmm``'s bf16 result), as fp32:
    x (G, R, K) bf16 with contiguous rows, K and R multiples of 32; ``wv`` W packed by
    :func:`amx_pack`; bias (G, 1, N) bf16 -> (G, R, N) fp32."""
    return _amx_forward(lib.amx_linear_out, x, wv, bias, torch.bfloat16, torch.float32, out, "amx_linear_out",
                        any_k=False)


def amx_linear_t(lib: ctypes.CDLL, g: torch.Tensor, wtv: torch.Tensor, k: int,
                 out: Optional[torch.Tensor] = None) -> torch.Tensor:
    """``g W^T`` in bf16 (``torch.bmm``'s): g (G, R, N) contiguous bf16 with R and N multiples of 32,
    ``wtv`` W (G, k, N) packed by :func:`amx_pack` -> (G, R, k) bf16."""
    G, R, N = g.shape
    _check(g, torch.bfloat16, G * R * N, "amx_linear_t: g")
    if not _amx_shape_ok(R, N):
        raise ValueError(f"amx_linear_t: R={R}, N={N} must be multiples of {AMX_BLOCK}")
    _check(wtv, torch.bfloat16, G * amx_packed_size(k, N), "amx_linear_t: wtv")
    out = _out(out, (G, R, k), torch.bfloat16, "amx_linear_t")
    lib.amx_linear_t(g.data_ptr(), wtv.data_ptr(), G, R, N, k, out.data_ptr())
    return out
