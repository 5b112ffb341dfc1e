"""Propulsion (Gates §4) and rigid-body dynamics in the swimming plane.

Per fish, the force on the body is

    f = −d/dt ∫ m(u)·w(u)·n du − Σ L_i + D,

with m(u) the lateral added mass, w the normal velocity, L_i = c·v_i²·A_i the
momentum shed by each sharp-edged fin along its normal, and D the resistive
drag (skin friction along the body, cross-flow drag across it) that the paper
leaves out. The moment follows likewise.

The reactive term holds the body's own acceleration, and sideways the added
mass exceeds the body's mass, so it cannot be integrated explicitly. It is
carried instead as momentum (Kirchhoff's impulse form; Lamb 1932, ch. VI): the total momentum of body plus
entrained fluid, G (linear) and K (angular about the centre of mass), moves
only with the fin and drag impulses (and the Munk moment −U×G), and each step
the velocities q = (U, Ω) are solved from

    (M_body + M_added)·q = (G, K) − shape-change momentum.

The body's own shape-change momentum is zero in the body frame: exactly for
the linear part (the frame sits at the centre of mass) and, by the best-fit
alignment, to first order for the angular part. As Gates does, we take the
angular part as zero; the neglected remainder is second order in the bend
(a "falling cat" reorientation that no fluid-free fish could use anyway).
So without water a fish neither moves nor turns, whatever its shape does.

Positions move with the velocities of the step before (explicit Euler). The
fluid forces are semi-implicit: linearised about the old velocities, their
damping −D·q (D = −∂f/∂q, from ∂(k|v|v)/∂v = 2k|v|) joins the added mass in
the same solve, so quadratic drag and fin terms need no step bound for
stability. A guard still scales the impulses in states past
``CAP_LAMBDA_DT`` and counts each step it does so, per fish. The step is
bounded for accuracy by :func:`school.simulation.max_dt`.

Motion is planar in the swimming plane: surge, sway and yaw. The plane is
pitched by the fish's pitch angle about its lateral axis (no roll), so the
3-D velocity is surge·f + sway·l, with f = (cos p cos ψ, cos p sin ψ, sin p)
and l = (−sin ψ, cos ψ, 0).
"""

from __future__ import annotations

from collections import namedtuple
from operator import attrgetter
from typing import NamedTuple

import numpy as np
from numba import njit, prange

# The semi-implicit damping is stable at any λ·dt; past this the linearisation is no
# longer trusted and the guard scales the step's fluid impulses (and counts it).
# max_dt's pessimistic bound keeps λ·dt ≤ 25, so ordinary runs never reach it.
CAP_LAMBDA_DT = 100.0
# Entries of the damping matrix D: its symmetric part's upper triangle by rows (6), then its
# skew part's entries 12, 13, 23 (3; only Lighthill's trailing-edge term has one).
NDAMP = 9


class BodyConstants(NamedTuple):
    """Per-species constants of :func:`advance`, packed once by :func:`body_constants`.

    density : float, kg/m³, the body's.  fin : float, fin coefficient c/ρ of
    L = c·v²·A (dimensionless).  flat_plate : bool, skin friction from the
    flat-plate law, turbulent: from the turbulent plate's alone (else the constant C_f
    ``skin_friction``).  friction :
    float, factor on the flat-plate C_f(Re) (:func:`skin_friction`).  viscosity : float, m²/s,
    the water's kinematic viscosity.  cross_flow : float, C_d across the body.  mass, added, depth,
    wet : (n,) dimensionless tables (:class:`school.body.BodyTables`).
    fin_seg (F,) int, fin_frac (F,), fin_area (F,) /L², fin_on (F,) bool: the
    fins that shed momentum in the swimming plane by Gates' term.  trailing_edge :
    float, the added mass per length at the caudal fin's trailing edge / (ρ_water·L²),
    ¼π·span²·β, when the caudal fin sheds by Lighthill's large-amplitude term (else 0).
    """

    density: float
    fin: float
    flat_plate: bool
    turbulent: bool
    skin_friction: float
    friction: float
    viscosity: float
    cross_flow: float
    mass: np.ndarray
    added: np.ndarray
    depth: np.ndarray
    wet: np.ndarray
    fin_seg: np.ndarray
    fin_frac: np.ndarray
    fin_area: np.ndarray
    fin_on: np.ndarray
    trailing_edge: float


def body_constants(body, tables) -> BodyConstants:
    """Pack a :class:`school.species.Body` and its :class:`school.body.BodyTables` for :func:`advance`."""
    h = body.hydro
    fin_on = tables.fin_planar.copy()
    te = 0.0
    if h.caudal == "lighthill":  # the caudal fin (always the first) sheds by the trailing-edge term instead
        fin_on[0] = False
        te = 0.25 * np.pi * float(tables.fin_span[0]) ** 2 * float(h.added_mass)
    return BodyConstants(
        density=float(body.density), fin=float(h.fin), flat_plate=h.friction_law == "flat_plate",
        turbulent=h.friction_law == "turbulent",
        skin_friction=float(h.skin_friction), friction=float(h.friction_factor), viscosity=float(h.viscosity),
        cross_flow=float(h.cross_flow), mass=tables.mass, added=tables.added, depth=tables.depth, wet=tables.wet,
        fin_seg=tables.fin_seg, fin_frac=tables.fin_frac, fin_area=tables.fin_area, fin_on=fin_on,
        trailing_edge=te,
    )


class MotionState(namedtuple("MotionState", "shape shape_new shape_rate momentum spin q yaw pitch position velocity "
                                           "heading backbone length capped")):
    """The arrays of a swimming group that :func:`advance` reads and writes (N fish, n segments).

    shape, shape_new (N, n+1, 2) m: body-frame control points at t and t+dt
    (shape is overwritten with shape_new).  shape_rate (N, n+1, 2) m/s: their
    rate at t, overwritten with the rate at t+dt.  momentum (N, 2) kg·m/s and
    spin (N,) kg·m²/s: total momentum G, K in the world plane.  q (N, 3):
    planar velocities (U_x, U_y m/s, Ω rad/s).  yaw, pitch (N,) rad.
    position, velocity, heading (N, 3).  backbone (N, n+1, 3) m, world, output.
    length (N,) m.  capped (N,) int64: steps in which the guard of
    :func:`_momentum_and_pose` scaled the fluid impulses (counted up).  Field names are those of :class:`school.simulation.Group`.
    """

    __slots__ = ()

    @classmethod
    def of(cls, group) -> "MotionState":
        """The group's arrays themselves (no copy), by name."""
        return cls._make(attrgetter(*cls._fields)(group))


RE_MIN = 1.0e3  # below it neither flat-plate law holds; C_f is held at its value there


@njit(cache=True)
def skin_friction(re):
    """Flat-plate skin-friction coefficient at Reynolds number ``re`` = U·L/ν (dimensionless).

    Laminar Blasius C_f = 1.328·Re^-1/2, and past the transition the mixed
    laminar–turbulent plate of Prandtl–Schlichting, 0.074·Re^-1/5 − 1700/Re
    (transition at Re ≈ 5·10⁵; the larger of the two is taken, which joins
    them continuously). Schlichting, Boundary-Layer Theory, ch. 21; fish live
    at Re 10⁴–10⁶ (Webb 1975).
    """
    re = max(re, RE_MIN)
    return max(1.328 / np.sqrt(re), 0.074 * re ** -0.2 - 1700.0 / re)


@njit(cache=True)
def turbulent_friction(re):
    """Skin-friction coefficient of a flat plate with a turbulent boundary layer from its leading
    edge, 0.074·Re^-1/5 (Prandtl; Schlichting, Boundary-Layer Theory, ch. 21), Re held ≥ RE_MIN.
    Webb, Kostecki & Stevens 1984 (JEB 109:77) measure swimming trout's drag power at two to three
    times this plate's, the boundary-layer thinning of an undulating body (Bone & Lighthill)."""
    return 0.074 * max(re, RE_MIN) ** -0.2


@njit(cache=True, inline="always")
def _frame(yaw, pitch):
    """Cosine and sine of yaw and of pitch (rad)."""
    cy = np.cos(yaw)
    sy = np.sin(yaw)
    cp = np.cos(pitch)
    sp = np.sin(pitch)
    return cy, sy, cp, sp


@njit(cache=True, inline="always")
def _world_point(x, i, cy, sy):
    """World-plane offset of body-frame point i of x (n+1, 2)."""
    return cy * x[i, 0] - sy * x[i, 1], sy * x[i, 0] + cy * x[i, 1]


@njit(cache=True, inline="always")
def _fluid_forces(x, xd, L, cy, sy, ux, uy, om, inv_ds, rho_w, b, d):
    """Drag on the segments of one fish at t, and the masses the step needs.

    x, xd (n+1, 2) body-frame points (m) and their rates (m/s). Returns the
    force (fx, fy) N and moment mz N·m in the world plane, the damping rate
    lam 1/s of the forces, the lateral mass m_lat kg and the inertia kg·m²
    about the centre of mass. d (NDAMP,) is overwritten with the damping matrix
    D = −∂(f, m)/∂q (the symmetric 3×3's upper triangle by rows, then the
    skew part, zero here; kg/s, kg·m/s, kg·m²/s).
    """
    n = x.shape[0] - 1
    L2 = L * L
    L3 = L2 * L
    # The damping rate of each force, 2k|v|/m_eff with 1/m_eff = 1/M + r²/I,
    # is summed in separable parts (l_t, l_n, l_r) so one pass serves.
    m_body = 0.0
    m_lat = 0.0
    inertia = 0.0
    l_t = 0.0
    l_n = 0.0
    l_r = 0.0
    fx = 0.0
    fy = 0.0
    mz = 0.0
    d[:] = 0.0
    cf = b.skin_friction
    if b.flat_plate:  # on the body's own Reynolds number, from the rigid speed
        cf = b.friction * skin_friction(np.sqrt(ux * ux + uy * uy) * L / b.viscosity)
    elif b.turbulent:
        cf = b.friction * turbulent_friction(np.sqrt(ux * ux + uy * uy) * L / b.viscosity)
    # world-plane offset and velocity of control point j, carried to j+1
    bx, by = _world_point(x, 0, cy, sy)
    vbx = ux - om * by + cy * xd[0, 0] - sy * xd[0, 1]
    vby = uy + om * bx + sy * xd[0, 0] + cy * xd[0, 1]
    for j in range(n):
        ax = bx
        ay = by
        vax = vbx
        vay = vby
        bx, by = _world_point(x, j + 1, cy, sy)
        vbx = ux - om * by + cy * xd[j + 1, 0] - sy * xd[j + 1, 1]
        vby = uy + om * bx + sy * xd[j + 1, 0] + cy * xd[j + 1, 1]
        tx = (ax - bx) * inv_ds
        ty = (ay - by) * inv_ds
        nx = -ty
        ny = tx
        rx = 0.5 * (ax + bx)
        ry = 0.5 * (ay + by)
        vx = 0.5 * (vax + vbx)
        vy = 0.5 * (vay + vby)
        vt = vx * tx + vy * ty
        vn = vx * nx + vy * ny
        kt = 0.5 * rho_w * cf * b.wet[j] * L2 * abs(vt)
        kn = 0.5 * rho_w * b.cross_flow * b.depth[j] * L2 * abs(vn)
        ft = -kt * vt
        fn = -kn * vn
        sfx = ft * tx + fn * nx
        sfy = ft * ty + fn * ny
        fx += sfx
        fy += sfy
        mz += rx * sfy - ry * sfx
        r2 = rx * rx + ry * ry
        mj = b.density * b.mass[j] * L3
        aj = rho_w * b.added[j] * L3
        m_body += mj
        m_lat += mj + aj
        inertia += (mj + aj) * r2
        l_t += kt
        l_n += kn
        l_r += (kt + kn) * r2
        # ∂(k|v|v)/∂v = 2k|v| along t and n; (t, r×t) and (n, r×n) map q onto them
        ct = rx * ty - ry * tx
        cn = rx * ny - ry * nx
        d[0] += 2.0 * (kt * tx * tx + kn * nx * nx)
        d[1] += 2.0 * (kt * tx * ty + kn * nx * ny)
        d[2] += 2.0 * (kt * tx * ct + kn * nx * cn)
        d[3] += 2.0 * (kt * ty * ty + kn * ny * ny)
        d[4] += 2.0 * (kt * ty * ct + kn * ny * cn)
        d[5] += 2.0 * (kt * ct * ct + kn * cn * cn)
    lam = 2.0 * (l_t / m_body + l_n / m_lat + l_r / inertia)
    return fx, fy, mz, lam, m_lat, inertia


@njit(cache=True, inline="always")
def _fin_forces(x, xd, L, cy, sy, ux, uy, om, inv_ds, rho_w, b, m_lat, inertia, fx, fy, mz, lam, d):
    """Add the momentum shed by the sharp-edged fins, L = c·ρ·A·|v_n|·v_n (Gates §4), to the
    force, moment, damping rate and damping matrix d (NDAMP,) of :func:`_fluid_forces`; returns
    them (fx, fy, mz, lam); d is added to in place."""
    L2 = L * L
    for k in range(b.fin_seg.shape[0]):
        if not b.fin_on[k]:
            continue
        j = b.fin_seg[k]
        w = b.fin_frac[k]
        ax, ay = _world_point(x, j, cy, sy)
        bx, by = _world_point(x, j + 1, cy, sy)
        nx = -(ay - by) * inv_ds
        ny = (ax - bx) * inv_ds
        rx = ax + w * (bx - ax)
        ry = ay + w * (by - ay)
        dx = xd[j, 0] + w * (xd[j + 1, 0] - xd[j, 0])
        dy = xd[j, 1] + w * (xd[j + 1, 1] - xd[j, 1])
        vx = ux - om * ry + cy * dx - sy * dy
        vy = uy + om * rx + sy * dx + cy * dy
        vn = vx * nx + vy * ny
        kf = b.fin * rho_w * b.fin_area[k] * L2
        lf = -kf * abs(vn) * vn
        lam += 2.0 * kf * abs(vn) * (1.0 / m_lat + (rx * rx + ry * ry) / inertia)
        fx += lf * nx
        fy += lf * ny
        mz += rx * lf * ny - ry * lf * nx
        _add_normal_damping(d, 2.0 * kf * abs(vn), nx, ny, rx * ny - ry * nx)
    return fx, fy, mz, lam


@njit(cache=True, inline="always")
def _add_normal_damping(d, k, nx, ny, cn):
    """Add a damping k (kg/s) along the unit normal (nx, ny) acting at a point of moment arm
    cn = r×n (m) to the damping matrix d (6,): k·(n, cn)(n, cn)ᵀ, upper triangle by rows."""
    d[0] += k * nx * nx
    d[1] += k * nx * ny
    d[2] += k * nx * cn
    d[3] += k * ny * ny
    d[4] += k * ny * cn
    d[5] += k * cn * cn


@njit(cache=True, inline="always")
def _trailing_edge(x, xd, L, cy, sy, ux, uy, om, inv_ds, rho_w, b, m_lat, inertia, fx, fy, mz, lam, d):
    """Add the wake's reaction at the caudal fin's trailing edge (Lighthill 1971, Proc R Soc B
    179:125, large-amplitude elongated-body theory), F = m·w·u·n − ½·m·w²·τ, to the force,
    moment, damping rate and damping matrix d (NDAMP,) of :func:`_fluid_forces`; returns them
    (fx, fy, mz, lam), d added to in place.

    τ is the tailward tangent of the last segment, n its normal, u = v·τ and w = v·n the
    tangential and normal velocity of the tail point, m = ρ·¼π·span²·β the added mass per
    length of the trailing edge. The fluid momentum m·w·n leaves the tail into the wake at
    the rate −u; the second term is the trailing edge's pressure. Averaged over a beat it
    is the small-amplitude thrust ½m(⟨h_t²⟩ − U²⟨h_x²⟩), which vanishes only at slip 1.
    The whole of −∂F/∂v joins the implicit damping: its symmetric part −m·u·n nᵀ (held
    ≥ 0, a damping while the water passes the tail backwards) and its skew part
    m·w·(τ nᵀ − n τᵀ). The skew part does no work, but explicit it is a rotation of rate
    m·w/M that explicit Euler amplifies: during a C-start it made the peak acceleration
    at dt = 2 ms 27 % above the converged one.
    """
    n = x.shape[0] - 1
    ax, ay = _world_point(x, n - 1, cy, sy)
    bx, by = _world_point(x, n, cy, sy)
    tx = (bx - ax) * inv_ds
    ty = (by - ay) * inv_ds
    nx = -ty
    ny = tx
    vx = ux - om * by + cy * xd[n, 0] - sy * xd[n, 1]
    vy = uy + om * bx + sy * xd[n, 0] + cy * xd[n, 1]
    u = vx * tx + vy * ty
    w = vx * nx + vy * ny
    m = b.trailing_edge * rho_w * L * L
    gx = m * (w * u * nx - 0.5 * w * w * tx)
    gy = m * (w * u * ny - 0.5 * w * w * ty)
    fx += gx
    fy += gy
    mz += bx * gy - by * gx
    k = max(-m * u, 0.0)  # damping along n while the water passes the tail backwards
    lam += k * (1.0 / m_lat + (bx * bx + by * by) / inertia)
    cn = bx * ny - by * nx
    _add_normal_damping(d, k, nx, ny, cn)
    # the skew part m·w·(τ nᵀ − n τᵀ), mapped onto q by (τ, r×τ) and (n, r×n)
    ct = bx * ty - by * tx
    mw = m * w
    d[6] += mw * (tx * ny - nx * ty)
    d[7] += mw * (tx * cn - nx * ct)
    d[8] += mw * (ty * cn - ny * ct)
    lam += abs(mw) * (1.0 / m_lat + (bx * bx + by * by) / inertia)
    return fx, fy, mz, lam


@njit(cache=True, inline="always")
def _momentum_and_pose(G, K, position, yaw, f, fx, fy, mz, lam, d, ux, uy, om, cy, sy, cp, sp, dt):
    """Move the momentum G (N, 2), K (N,) of fish f by the explicit part of the step's impulses,
    and its position (N, 3) and yaw (N,) by the old velocities; returns the guard's factor (1: none).

    The fluid force is linearised about the old velocities q0, f(q) ≈ f0 − D·(q − q0)
    (semi-implicit Euler), so the explicit part f0 + D·q0 goes in here and −dt·D·q
    joins the velocity solve (:func:`_velocity_solve`, :func:`_implicit_momentum`).
    That damping is stable at any step; the guard only acts past ``CAP_LAMBDA_DT``.
    """
    cap = CAP_LAMBDA_DT / (lam * dt) if lam * dt > CAP_LAMBDA_DT else 1.0
    munk = ux * G[f, 1] - uy * G[f, 0]
    G[f, 0] += dt * cap * (fx + d[0] * ux + (d[1] + d[6]) * uy + (d[2] + d[7]) * om)
    G[f, 1] += dt * cap * (fy + (d[1] - d[6]) * ux + d[3] * uy + (d[4] + d[8]) * om)
    K[f] += dt * (cap * (mz + (d[2] - d[7]) * ux + (d[4] - d[8]) * uy + d[5] * om) - munk)
    surge = cy * ux + sy * uy
    sway = -sy * ux + cy * uy
    position[f, 0] += dt * (surge * cp * cy - sway * sy)
    position[f, 1] += dt * (surge * cp * sy + sway * cy)
    position[f, 2] += dt * (surge * sp)
    yaw[f] += dt * om
    return cap


@njit(cache=True, inline="always")
def _implicit_momentum(G, K, f, q, d, w):
    """Take the implicit impulse −w·D·q (w = dt·cap, s) of the new velocities q (3,) from the
    momentum G (N, 2), K (N,) of fish f, which then holds the momentum after the step."""
    G[f, 0] -= w * (d[0] * q[0] + (d[1] + d[6]) * q[1] + (d[2] + d[7]) * q[2])
    G[f, 1] -= w * ((d[1] - d[6]) * q[0] + d[3] * q[1] + (d[4] + d[8]) * q[2])
    K[f] -= w * ((d[2] - d[7]) * q[0] + (d[4] - d[8]) * q[1] + d[5] * q[2])


@njit(cache=True, inline="always")
def _solve3(a11, a12, a13, a22, a23, a33, s12, s13, s23, r1, r2, r3):
    """Solve the 3×3 system A·q = r by Cramer's rule, A = S + K with S symmetric (upper triangle
    a..) and K skew (k12 = s12, k13 = s13, k23 = s23, k_ji = −k_ij). With K = 0 the arithmetic is
    that of the symmetric solve (every skew term adds an exact 0)."""
    b12 = a12 + s12
    b21 = a12 - s12
    b13 = a13 + s13
    b31 = a13 - s13
    b23 = a23 + s23
    b32 = a23 - s23
    c11 = a22 * a33 - b23 * b32
    c12 = b23 * b31 - b21 * a33
    c13 = b21 * b32 - a22 * b31
    det = a11 * c11 + b12 * c12 + b13 * c13
    c21 = b13 * b32 - b12 * a33
    c22 = a11 * a33 - b13 * b31
    c23 = b12 * b31 - a11 * b32
    c31 = b12 * b23 - b13 * a22
    c32 = b13 * b21 - a11 * b23
    c33 = a11 * a22 - b12 * b21
    return ((c11 * r1 + c21 * r2 + c31 * r3) / det, (c12 * r1 + c22 * r2 + c32 * r3) / det,
            (c13 * r1 + c23 * r2 + c33 * r3) / det)


@njit(cache=True, inline="always")
def _velocity_solve(x_old, x_new, xd, g0, g1, k, L, cy, sy, cp, sp, position, backbone, inv_ds, rho_w, b, dt, d, w):
    """Velocities (U_x, U_y, Ω) of one fish from (M_body + M_added + w·D)·q = (G, K) − shape-change momentum.

    x_old, x_new (n+1, 2) m: body-frame points at t and t+dt; xd (n+1, 2) is
    overwritten with their rate (m/s) and x_old with x_new. g0, g1 kg·m/s and
    k kg·m²/s: the momentum G, K after the explicit impulses. cy, sy, cp, sp:
    cosine and sine of the new yaw and pitch; position (3,) m the new position.
    d (NDAMP,): the fluid damping matrix D; w = dt·cap (s) its weight. The same
    pass writes the world backbone (n+1, 3) m at t+dt, which needs the pose only.
    """
    n = x_old.shape[0] - 1
    L3 = L * L * L
    a11 = 0.0
    a12 = 0.0
    a22 = 0.0
    a13 = 0.0
    a23 = 0.0
    a33 = 0.0
    r1 = g0
    r2 = g1
    r3 = k
    mt = 0.0
    hx = cp * cy
    hy = cp * sy
    _point_out(x_old, x_new, xd, 0, dt, position, backbone, hx, hy, sp, cy, sy)
    bx, by = _world_point(x_new, 0, cy, sy)
    for j in range(n):
        _point_out(x_old, x_new, xd, j + 1, dt, position, backbone, hx, hy, sp, cy, sy)
        ax = bx
        ay = by
        bx, by = _world_point(x_new, j + 1, cy, sy)
        nx = -(ay - by) * inv_ds
        ny = (ax - bx) * inv_ds
        rx = 0.5 * (ax + bx)
        ry = 0.5 * (ay + by)
        dxb = 0.5 * (xd[j, 0] + xd[j + 1, 0])
        dyb = 0.5 * (xd[j, 1] + xd[j + 1, 1])
        sx = cy * dxb - sy * dyb
        sy_ = sy * dxb + cy * dyb
        m = b.density * b.mass[j] * L3
        a = rho_w * b.added[j] * L3
        cr = rx * ny - ry * nx
        sn = sx * nx + sy_ * ny
        mt += m
        a11 += a * nx * nx
        a12 += a * nx * ny
        a22 += a * ny * ny
        a13 += a * cr * nx
        a23 += a * cr * ny
        a33 += m * (rx * rx + ry * ry) + a * cr * cr
        r1 -= a * nx * sn
        r2 -= a * ny * sn
        r3 -= a * cr * sn  # the body's own shape spin is zero in this frame (see above)
    return _solve3(a11 + mt + w * d[0], a12 + w * d[1], a13 + w * d[2], a22 + mt + w * d[3], a23 + w * d[4],
                   a33 + w * d[5], w * d[6], w * d[7], w * d[8], r1, r2, r3)


@njit(cache=True, inline="always")
def _point_out(x_old, x_new, xd, i, dt, position, backbone, hx, hy, hz, cy, sy):
    """Point i of one fish: its body-frame rate xd[i] (m/s), its world backbone point (m) at
    t+dt from the new pose (heading hx, hy, hz; yaw cosine and sine cy, sy), and x_old[i] = x_new[i]."""
    bxf = x_new[i, 0]
    byl = x_new[i, 1]
    xd[i, 0] = (bxf - x_old[i, 0]) / dt
    xd[i, 1] = (byl - x_old[i, 1]) / dt
    backbone[i, 0] = position[0] + bxf * hx - byl * sy
    backbone[i, 1] = position[1] + bxf * hy + byl * cy
    backbone[i, 2] = position[2] + bxf * hz
    x_old[i, 0] = bxf
    x_old[i, 1] = byl


@njit(cache=True, inline="always")
def _world_outputs(q, velocity, heading, cy, sy, cp, sp):
    """One fish's velocity and heading (3,) at t+dt from its planar velocities q (3,).
    cy, sy, cp, sp: cosine and sine of its yaw and pitch."""
    ux = q[0]
    uy = q[1]
    surge = cy * ux + sy * uy
    sway = -sy * ux + cy * uy
    hx = cp * cy
    hy = cp * sy
    velocity[0] = surge * hx - sway * sy
    velocity[1] = surge * hy + sway * cy
    velocity[2] = surge * sp
    heading[0] = hx
    heading[1] = hy
    heading[2] = sp


@njit(cache=True)
def advance_fish(f, x_old, x_new, xdot, G, K, q, yaw, pitch, position, length, velocity, heading, backbone, capped, d,
                 b, rho_w, dt):
    """Fish ``f``'s step of :func:`advance` (also the CUDA kernel's, :mod:`school.cuda`); ``d`` (NDAMP,) is its
    damping scratch."""
    n = x_old.shape[1] - 1
    L = length[f]
    inv_ds = n / L  # control points are exactly L/n apart
    cy, sy, cp, sp = _frame(yaw[f], pitch[f])
    ux = q[f, 0]
    uy = q[f, 1]
    om = q[f, 2]
    fx, fy, mz, lam, m_lat, inertia = _fluid_forces(x_old[f], xdot[f], L, cy, sy, ux, uy, om, inv_ds,
                                                    rho_w, b, d)
    fx, fy, mz, lam = _fin_forces(x_old[f], xdot[f], L, cy, sy, ux, uy, om, inv_ds, rho_w, b,
                                  m_lat, inertia, fx, fy, mz, lam, d)
    if b.trailing_edge > 0.0:
        fx, fy, mz, lam = _trailing_edge(x_old[f], xdot[f], L, cy, sy, ux, uy, om, inv_ds, rho_w, b,
                                         m_lat, inertia, fx, fy, mz, lam, d)
    cap = _momentum_and_pose(G, K, position, yaw, f, fx, fy, mz, lam, d, ux, uy, om, cy, sy, cp, sp, dt)
    if cap < 1.0:
        capped[f] += 1
    cy, sy, cp, sp = _frame(yaw[f], pitch[f])  # the new pose
    q[f, 0], q[f, 1], q[f, 2] = _velocity_solve(x_old[f], x_new[f], xdot[f], G[f, 0], G[f, 1], K[f], L, cy, sy,
                                                cp, sp, position[f], backbone[f], inv_ds, rho_w, b, dt, d,
                                                dt * cap)
    _implicit_momentum(G, K, f, q[f], d, dt * cap)
    _world_outputs(q[f], velocity[f], heading[f], cy, sy, cp, sp)


@njit(cache=True, parallel=True)
def advance(s, b, rho_w, dt):
    """One step of propulsion and dynamics for all fish of a species.

    s : :class:`MotionState`, advanced in place.  b : :class:`BodyConstants`
    of the species.  rho_w : float, water density kg/m³.  dt : float, s.
    """
    # The loop's arrays leave the tuples first, one statement each: inside a prange,
    # writes through a namedtuple field, or through names unpacked from one tuple,
    # are silently lost (numba issues 7135, 10338).
    x_old = s.shape
    x_new = s.shape_new
    xdot = s.shape_rate
    G = s.momentum
    K = s.spin
    q = s.q
    yaw = s.yaw
    pitch = s.pitch
    position = s.position
    length = s.length
    velocity = s.velocity
    heading = s.heading
    backbone = s.backbone
    capped = s.capped
    damping = np.empty((x_old.shape[0], NDAMP))  # D of each fish, scratch of the step
    for f in prange(x_old.shape[0]):
        advance_fish(f, x_old, x_new, xdot, G, K, q, yaw, pitch, position, length, velocity, heading, backbone, capped,
                     damping[f], b, rho_w, dt)
