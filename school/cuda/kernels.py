"""CUDA kernels of the swimmer body step: one thread per fish, calling the CPU kernels' helpers.

Each kernel is the body of the matching CPU ``prange`` loop with ``f =
cuda.grid(1)``: :func:`control` of :func:`school.controllers.control`,
:func:`shapes` of :func:`school.body.shapes`, :func:`advance` of
:func:`school.dynamics.advance`. The per-fish maths are the CPU modules'
``@njit`` helpers, which numba's CUDA target compiles as device functions
(``numba.cuda.target.CUDATypingContext.resolve_value_type``). The loop glue
here is what could drift from the CPU loops; tests/test_cuda.py runs both
and compares them.

Arguments are the same records the CPU kernels take (``ControlState``,
``CommandArrays``, ``ControlConstants``, ``MotionState``, ``BodyConstants``)
holding device arrays, and arrays are always passed inside a tuple: numba's
simulator then hands them to the helpers as they are (a bare array argument
it wraps in a checking proxy that compiled helpers cannot take). Launch with
:func:`launch`.
"""

from __future__ import annotations

import numpy as np
from numba import cuda, float64

from .. import controllers as ctl
from . import overloads  # noqa: F401  (scalar functions the helpers call, for the CUDA target)
from ..body import _shape_one
from ..dynamics import NDAMP, advance_fish

THREADS_PER_BLOCK = 128  # 4 warps: the dynamics thread holds ~100 live doubles, so registers, not threads, bound occupancy


def launch(kernel, n: int, *args, simulator: bool = False) -> None:
    """Run ``kernel`` on one thread per fish of ``n``. The simulator runs every thread of a block
    in Python, so there a block is no wider than the school."""
    if n == 0:
        return
    tpb = min(THREADS_PER_BLOCK, n) if simulator else THREADS_PER_BLOCK
    kernel[(n + tpb - 1) // tpb, tpb](*args)


@cuda.jit
def control(s, cmd, k, dt):
    """:func:`school.controllers.control` for fish ``cuda.grid(1)``: the controller and its angles."""
    f = cuda.grid(1)
    theta = s.theta
    if f >= theta.shape[0]:
        return
    p = k.params
    k_wave = 2.0 * np.pi / p[ctl.P_LAMBDA]
    s.event_kind[f], s.event_value[f], s.pitch[f] = ctl.control_fish(
        theta, f, s.ctl[f], s.length[f], s.alive[f], s.yaw[f], s.q[f, 0], s.q[f, 1], s.amplitude_scale[f], s.pitch[f],
        cmd.mode[f], cmd.speed[f], cmd.frequency[f], cmd.turn[f], cmd.escape[f], cmd.climb[f], cmd.strength[f],
        cmd.bias[f], p, k.env, k.denv, k.s_mid, k.turn_w, k.rs_w, k.flex, k_wave, dt)


@cuda.jit
def shapes(a):
    """:func:`school.body.shapes` for fish ``cuda.grid(1)``: its body-frame points from its angles.
    a: the tuple (theta, length, mass, rest, out) of that function's arguments."""
    f = cuda.grid(1)
    theta = a[0]
    if f >= theta.shape[0]:
        return
    _shape_one(theta[f], a[2], a[3], a[1][f] / theta.shape[1], a[4][f])


@cuda.jit
def advance(s, b, rho_w, dt):
    """:func:`school.dynamics.advance` for fish ``cuda.grid(1)``: forces, momentum, pose, velocities, outputs."""
    f = cuda.grid(1)
    x_old = s.shape
    if f >= x_old.shape[0]:
        return
    d = cuda.local.array(NDAMP, float64)  # this fish's damping matrix, in registers or local memory
    advance_fish(f, x_old, s.shape_new, s.shape_rate, s.momentum, s.spin, s.q, s.yaw, s.pitch, s.position, s.length,
                 s.velocity, s.heading, s.backbone, s.capped, d, b, rho_w, dt)


@cuda.jit
def finite(arrays, bad):
    """Set bad[0] = 1 if an element of any (N, m) array of the tuple ``arrays`` is NaN or inf
    (one thread per fish; the host then names the fish, as :func:`school.group.check_finite`)."""
    f = cuda.grid(1)
    for a in arrays:  # a tuple of arrays: unrolled at compile time
        if f < a.shape[0]:
            for j in range(a.shape[1]):
                if not np.isfinite(a[f, j]):
                    bad[0] = 1
