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

Positions move with the velocities of the step before (explicit Euler); the
fluid forces are explicit, the inertia implicit. The stable step is bounded
by :func:`max_dt`.

Motion is planar in the swimming plane: surge, sway and yaw. The plane is
pitched by the fish's pitch angle about its lateral axis (no roll), so the
3-D velocity is surge·f + sway·l, with f = (cos p cos ψ, cos p sin ψ, sin p)
and l = (−sin ψ, cos ψ, 0).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

# hydro coefficient vector
H_FIN, H_CF, H_CD = range(3)


@njit(cache=True, inline="always")
def _frame(yaw, pitch):
    cy = np.cos(yaw)
    sy = np.sin(yaw)
    cp = np.cos(pitch)
    sp = np.sin(pitch)
    return cy, sy, cp, sp


@njit(cache=True, parallel=True)
def advance(x_old, x_new, xdot, G, K, q, yaw, pitch, position, velocity, heading, backbone,
            length, rho_w, rho_b, mass, added, depth, wet, fin_seg, fin_frac, fin_area, fin_on, hydro, dt):
    """One step of propulsion and dynamics for all fish of a species.

    Shapes: x_old, x_new, xdot (N, n+1, 2) body-frame control points (m) at t
    and t+dt and their rate at t (m/s; overwritten with the rate at t+dt);
    G (N, 2) kg·m/s and K (N,) kg·m²/s, total momentum in the world plane;
    q (N, 3) = (U_x, U_y, Ω) in the world plane; yaw, pitch (N,) rad;
    position, velocity, heading (N, 3); backbone (N, n+1, 3) world, output;
    length (N,) m; mass, added, depth, wet (n,) dimensionless tables
    (:class:`school.body.BodyTables`); fin tables (F,); hydro (3,) = (fin c/ρ,
    skin friction C_f, cross-flow C_d); rho_w, rho_b kg/m³; dt s.
    """
    n_fish = x_old.shape[0]
    n = x_old.shape[1] - 1
    n_fin = fin_seg.shape[0]
    for f in prange(n_fish):
        L = length[f]
        L2 = L * L
        L3 = L2 * L
        cy, sy, cp, sp = _frame(yaw[f], pitch[f])
        ux = q[f, 0]
        uy = q[f, 1]
        om = q[f, 2]

        # --- fluid forces at t, in the world plane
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
        inv_ds = n / L  # control points are exactly L/n apart
        # world-plane offset and velocity of control point j, carried to j+1
        bx = cy * x_old[f, 0, 0] - sy * x_old[f, 0, 1]
        by = sy * x_old[f, 0, 0] + cy * x_old[f, 0, 1]
        vbx = ux - om * by + cy * xdot[f, 0, 0] - sy * xdot[f, 0, 1]
        vby = uy + om * bx + sy * xdot[f, 0, 0] + cy * xdot[f, 0, 1]
        for j in range(n):
            ax = bx
            ay = by
            vax = vbx
            vay = vby
            bx = cy * x_old[f, j + 1, 0] - sy * x_old[f, j + 1, 1]
            by = sy * x_old[f, j + 1, 0] + cy * x_old[f, j + 1, 1]
            vbx = ux - om * by + cy * xdot[f, j + 1, 0] - sy * xdot[f, j + 1, 1]
            vby = uy + om * bx + sy * xdot[f, j + 1, 0] + cy * xdot[f, j + 1, 1]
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
            kt = 0.5 * rho_w * hydro[H_CF] * wet[j] * L2 * abs(vt)
            kn = 0.5 * rho_w * hydro[H_CD] * depth[j] * L2 * abs(vn)
            ft = -kt * vt
            fn = -kn * vn
            sfx = ft * tx + fn * nx
            sfy = ft * ty + fn * ny
            fx += sfx
            fy += sfy
            mz += rx * sfy - ry * sfx
            r2 = rx * rx + ry * ry
            mj = rho_b * mass[j] * L3
            aj = rho_w * added[j] * L3
            m_body += mj
            m_lat += mj + aj
            inertia += (mj + aj) * r2
            l_t += kt
            l_n += kn
            l_r += (kt + kn) * r2
        lam = 2.0 * (l_t / m_body + l_n / m_lat + l_r / inertia)
        for k in range(n_fin):
            if not fin_on[k]:
                continue
            j = fin_seg[k]
            w = fin_frac[k]
            ax = cy * x_old[f, j, 0] - sy * x_old[f, j, 1]
            ay = sy * x_old[f, j, 0] + cy * x_old[f, j, 1]
            bx = cy * x_old[f, j + 1, 0] - sy * x_old[f, j + 1, 1]
            by = sy * x_old[f, j + 1, 0] + cy * x_old[f, j + 1, 1]
            nx = -(ay - by) * inv_ds
            ny = (ax - bx) * inv_ds
            rx = ax + w * (bx - ax)
            ry = ay + w * (by - ay)
            dx = xdot[f, j, 0] + w * (xdot[f, j + 1, 0] - xdot[f, j, 0])
            dy = xdot[f, j, 1] + w * (xdot[f, j + 1, 1] - xdot[f, j, 1])
            vx = ux - om * ry + cy * dx - sy * dy
            vy = uy + om * rx + sy * dx + cy * dy
            vn = vx * nx + vy * ny
            kf = hydro[H_FIN] * rho_w * fin_area[k] * L2
            lf = -kf * abs(vn) * vn
            lam += 2.0 * kf * abs(vn) * (1.0 / m_lat + (rx * rx + ry * ry) / inertia)
            fx += lf * nx
            fy += lf * ny
            mz += rx * lf * ny - ry * lf * nx

        # Explicit forces are stable while lam·dt stays below 2; past 1 (only in
        # extreme states: max_dt keeps ordinary swimming well below), cap the
        # impulses at what stops the relative motion in one step.
        if lam * dt > 1.0:
            cap = 1.0 / (lam * dt)
            fx *= cap
            fy *= cap
            mz *= cap

        # --- momentum and positions
        munk = ux * G[f, 1] - uy * G[f, 0]
        G[f, 0] += dt * fx
        G[f, 1] += dt * fy
        K[f] += dt * (mz - munk)
        surge = cy * ux + sy * uy
        sway = -sy * ux + cy * uy
        position[f, 0] += dt * (surge * cp * cy - sway * sy)
        position[f, 1] += dt * (surge * cp * sy + sway * cy)
        position[f, 2] += dt * (surge * sp)
        yaw[f] += dt * om

        # --- new shape and its rate; solve for the new velocities
        cy, sy, cp, sp = _frame(yaw[f], pitch[f])
        a11 = 0.0
        a12 = 0.0
        a22 = 0.0
        a13 = 0.0
        a23 = 0.0
        a33 = 0.0
        r1 = G[f, 0]
        r2 = G[f, 1]
        r3 = K[f]
        mt = 0.0
        for i in range(n + 1):
            xdot[f, i, 0] = (x_new[f, i, 0] - x_old[f, i, 0]) / dt
            xdot[f, i, 1] = (x_new[f, i, 1] - x_old[f, i, 1]) / dt
        bx = cy * x_new[f, 0, 0] - sy * x_new[f, 0, 1]
        by = sy * x_new[f, 0, 0] + cy * x_new[f, 0, 1]
        for j in range(n):
            ax = bx
            ay = by
            bx = cy * x_new[f, j + 1, 0] - sy * x_new[f, j + 1, 1]
            by = sy * x_new[f, j + 1, 0] + cy * x_new[f, j + 1, 1]
            nx = -(ay - by) * inv_ds
            ny = (ax - bx) * inv_ds
            rx = 0.5 * (ax + bx)
            ry = 0.5 * (ay + by)
            dxb = 0.5 * (xdot[f, j, 0] + xdot[f, j + 1, 0])
            dyb = 0.5 * (xdot[f, j, 1] + xdot[f, j + 1, 1])
            sx = cy * dxb - sy * dyb
            sy_ = sy * dxb + cy * dyb
            m = rho_b * mass[j] * L3
            a = rho_w * added[j] * L3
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
        a11 += mt
        a22 += mt
        # symmetric 3x3 solve (Cramer)
        c11 = a22 * a33 - a23 * a23
        c12 = a13 * a23 - a12 * a33
        c13 = a12 * a23 - a13 * a22
        det = a11 * c11 + a12 * c12 + a13 * c13
        c22 = a11 * a33 - a13 * a13
        c23 = a12 * a13 - a11 * a23
        c33 = a11 * a22 - a12 * a12
        q[f, 0] = (c11 * r1 + c12 * r2 + c13 * r3) / det
        q[f, 1] = (c12 * r1 + c22 * r2 + c23 * r3) / det
        q[f, 2] = (c13 * r1 + c23 * r2 + c33 * r3) / det

        # --- world outputs at t+dt
        ux = q[f, 0]
        uy = q[f, 1]
        surge = cy * ux + sy * uy
        sway = -sy * ux + cy * uy
        hx = cp * cy
        hy = cp * sy
        hz = sp
        velocity[f, 0] = surge * hx - sway * sy
        velocity[f, 1] = surge * hy + sway * cy
        velocity[f, 2] = surge * hz
        heading[f, 0] = hx
        heading[f, 1] = hy
        heading[f, 2] = hz
        for i in range(n + 1):
            bxf = x_new[f, i, 0]
            byl = x_new[f, i, 1]
            backbone[f, i, 0] = position[f, 0] + bxf * hx - byl * sy
            backbone[f, i, 1] = position[f, 1] + bxf * hy + byl * cy
            backbone[f, i, 2] = position[f, 2] + bxf * hz
            x_old[f, i, 0] = bxf
            x_old[f, i, 1] = byl
