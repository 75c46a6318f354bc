"""The fused ELU kernel (``elu_kernel.c``), built on first use with the system C compiler.

Eager PyTorch evaluates the manual engine's ELU as five passes over memory (cast, clamp, exp,
subtract, maximum, and a cast back in bf16); ``elu_kernel.c`` does it in one, in place. The
shared library is compiled once per machine (``$CC`` or ``cc``, ``-O3 -march=native``) into
``$R2R_KERNEL_CACHE`` (default ``~/.cache/r2r_toolkit/kernels``), named by a hash of the source,
the flags and the machine, written atomically, and loaded with :mod:`ctypes`. Where there is no
compiler the engine falls back to the eager ops (``algo.elu_kernel=auto``) or stops with an
error (``algo.elu_kernel=c``).

The kernel's exp is Cephes' ``expf``; its fp32 results differ from the eager kernel's by at most
one ulp, and in bf16 the rounded results are the same (``tests/test_fast_sac.py``). The bias is
added in the same pass, in fp32 (the masters, not their bf16 copies), so the matmul before it
is a plain ``bmm``: ``baddbmm`` first copies the broadcast bias into its whole output.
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

SOURCE = Path(__file__).with_name("elu_kernel.c")
FLAGS = ("-O3", "-march=native", "-fno-math-errno", "-fno-trapping-math", "-mprefer-vector-width=512",
         "-shared", "-fPIC")
CHOICES = ("auto", "c", "eager")

_lib: Optional[ctypes.CDLL] = None
_tried = False
_error = ""


class KernelBuildError(RuntimeError):
    """The C kernel was asked for (``elu_kernel=c``) but could not be built or loaded."""


def cache_dir() -> Path:
    return Path(os.environ.get("R2R_KERNEL_CACHE", Path.home() / ".cache" / "r2r_toolkit" / "kernels"))


def _build() -> ctypes.CDLL:
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if not cc:
        raise KernelBuildError("no C compiler found (set CC, or use algo.elu_kernel=eager)")
    src = SOURCE.read_bytes()
    key = hashlib.sha256(src + " ".join((cc, *FLAGS, platform.machine(), platform.node())).encode()).hexdigest()[:16]
    out = cache_dir() / f"elu_{key}.so"
    if not out.is_file():
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(suffix=".so", dir=out.parent)
        os.close(fd)
        try:
            res = subprocess.run([cc, *FLAGS, "-o", tmp, str(SOURCE)], capture_output=True, text=True)
            if res.returncode != 0:
                raise KernelBuildError(f"{cc} failed: {res.stderr.strip().splitlines()[-1:] or res.returncode}")
            os.replace(tmp, out)  # atomic: a concurrent build sees the old state or the whole file
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    lib = ctypes.CDLL(str(out))
    for name in ("bias_elu_f32", "bias_elu_bf16"):
        getattr(lib, name).argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int64, ctypes.c_int64,
                                       ctypes.c_int64]
        getattr(lib, name).restype = None
    for name in ("elu_backward_f32", "elu_backward_bf16"):
        getattr(lib, name).argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p,
                                       ctypes.c_int64, ctypes.c_int64, ctypes.c_int64]
        getattr(lib, name).restype = None
    for name in ("cast_f32_to_bf16", "cast_bf16_to_f32"):
        getattr(lib, name).argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int64]
        getattr(lib, name).restype = None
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


def bias_elu_(lib: ctypes.CDLL, z: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    """``z <- elu(z + bias)`` in place; returns ``z``.

    Parameters
    ----------
    z : torch.Tensor
        (G, R, C) contiguous CPU tensor, float32 or bfloat16 (a layer's ``x W``).
    bias : torch.Tensor
        (G, 1, C) or (G, C) contiguous float32 (added in fp32 before the ELU).
    """
    if z.dim() != 3 or not z.is_contiguous() or z.device.type != "cpu":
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
            or src.device.type != "cpu" or dst.device.type != "cpu"):
        raise ValueError("copy_cast_: needs contiguous CPU tensors of one size")
    if src.dtype == torch.float32 and dst.dtype == torch.bfloat16:
        lib.cast_f32_to_bf16(src.data_ptr(), dst.data_ptr(), src.numel())
    elif src.dtype == torch.bfloat16 and dst.dtype == torch.float32:
        lib.cast_bf16_to_f32(src.data_ptr(), dst.data_ptr(), src.numel())
    else:
        raise ValueError(f"copy_cast_: {src.dtype} -> {dst.dtype} not float32 <-> bfloat16")
    return dst


def elu_backward_(lib: ctypes.CDLL, g: torch.Tensor, h: torch.Tensor, bias_grad: bool = True
                  ) -> tuple[torch.Tensor, Optional[torch.Tensor]]:
    """``dL/dz`` from ``dL/dh = g`` and the ELU output ``h``, in place on ``g``, and the bias gradient.

    Parameters
    ----------
    g : torch.Tensor
        (G, R, C) contiguous fp32 or bf16; overwritten with ``g * (h > 0 ? 1 : h + 1)``.
    h : torch.Tensor
        (G, R, C) of ``g``'s dtype, rows contiguous (e.g. the first R rows of a longer tape).
    bias_grad : bool
        Also return ``sum over R`` of the new ``g`` as (G, 1, C) fp32.
    """
    G, R, C = g.shape
    if (not g.is_contiguous() or h.shape != g.shape or h.dtype != g.dtype or h.stride(2) != 1
            or h.stride(1) != C or g.device.type != "cpu" or h.device.type != "cpu"):
        raise ValueError("elu_backward_: g contiguous, h of g's shape and dtype with contiguous rows")
    gb = torch.empty((G, 1, C), dtype=torch.float32) if bias_grad else None
    fn = {torch.float32: lib.elu_backward_f32, torch.bfloat16: lib.elu_backward_bf16}.get(g.dtype)
    if fn is None:
        raise ValueError(f"elu_backward_: dtype {g.dtype} not float32/bfloat16")
    fn(g.data_ptr(), h.data_ptr(), h.stride(0), None if gb is None else gb.data_ptr(), G, R, C)
    return g, gb
