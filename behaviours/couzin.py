"""Couzin et al. 2002 zonal model (J Theor Biol 218:1).

Around each fish: a zone of repulsion (d < r_r), of orientation
(r_r ≤ d < r_r + Δr_o) and of attraction (r_r + Δr_o ≤ d < r_r + Δr_o + Δr_a),
all lengths in the focal fish's body lengths; neighbours in the blind sector
(360° − α) behind it are not seen (the neighbour search leaves them out).

* Repulsion takes priority: d = −Σ r̂_ij over the repulsion zone.
* Otherwise d = ½(d_o + d_a), d_o = Σ v̂_j (orientation zone),
  d_a = Σ r̂_ij (attraction zone); one of them alone if the other zone is
  empty; the current direction if no neighbour is seen.
* d is perturbed by spherically wrapped Gaussian noise of sd σ and the fish
  turns toward it by at most θ·τ (τ the behaviour period).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .rules import offset

__all__ = ["zonal_direction", "perturb", "limit_turn", "couzin_direction"]


@njit(cache=True, parallel=True)
def zonal_direction(pos, vdir, length, index, count, r_r, dr_o, dr_a):
    """Desired unit direction d_i (N, 3) of the zonal rules.

    Parameters
    ----------
    pos : (N, 3) m.   vdir : (N, 3) unit direction of travel.   length : (N,) m.
    index, count : visible neighbour lists (any order).
    r_r, dr_o, dr_a : float, BL.
    """
    n = pos.shape[0]
    out = np.empty((n, 3))
    for i in prange(n):
        L = length[i]
        rr = r_r * L
        ro = (r_r + dr_o) * L
        ra = (r_r + dr_o + dr_a) * L
        rx, ry, rz, nr = 0.0, 0.0, 0.0, 0  # repulsion zone: sum of −r̂, count
        ox, oy, oz, no = 0.0, 0.0, 0.0, 0  # orientation zone: sum of v̂
        ax, ay, az, na = 0.0, 0.0, 0.0, 0  # attraction zone: sum of r̂
        for k in range(count[i]):
            j = index[i, k]
            dx, dy, dz = offset(pos, j, pos, i)
            d = np.sqrt(dx * dx + dy * dy + dz * dz)
            if d == 0.0:
                continue
            if d < rr:
                rx -= dx / d
                ry -= dy / d
                rz -= dz / d
                nr += 1
            elif d < ro:
                ox += vdir[j, 0]
                oy += vdir[j, 1]
                oz += vdir[j, 2]
                no += 1
            elif d < ra:
                ax += dx / d
                ay += dy / d
                az += dz / d
                na += 1
        if nr > 0:
            x, y, z = rx, ry, rz
        elif no > 0 and na > 0:
            x, y, z = 0.5 * (ox + ax), 0.5 * (oy + ay), 0.5 * (oz + az)
        elif no > 0:
            x, y, z = ox, oy, oz
        elif na > 0:
            x, y, z = ax, ay, az
        else:
            x, y, z = vdir[i, 0], vdir[i, 1], vdir[i, 2]
        m = np.sqrt(x * x + y * y + z * z)
        if m < 1e-12:  # exact cancellation: keep going straight
            x, y, z = vdir[i, 0], vdir[i, 1], vdir[i, 2]
            m = np.sqrt(x * x + y * y + z * z)
        out[i, 0] = x / m
        out[i, 1] = y / m
        out[i, 2] = z / m
    return out


def perturb(d: np.ndarray, normals: np.ndarray, sigma: float) -> np.ndarray:
    """Rotate unit vectors ``d`` (N, 3) by spherically wrapped Gaussian noise.

    ``normals`` (N, 3) are standard normals from the caller's Generator; their
    part tangent to ``d``, times σ, is the rotation (angle |t|, toward t), so
    the angle is Rayleigh-distributed with sd σ per tangent axis.
    """
    t = sigma * (normals - np.sum(normals * d, axis=1, keepdims=True) * d)
    a = np.linalg.norm(t, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        tu = np.where(a > 0.0, t / a, 0.0)
    out = np.cos(a) * d + np.sin(a) * tu
    return out / np.linalg.norm(out, axis=1, keepdims=True)


@njit(cache=True, parallel=True)
def limit_turn(h, d, max_angle):
    """Turn unit vectors ``h`` (N, 3) toward ``d`` (N, 3) by at most ``max_angle`` rad.

    Great-circle rotation; when ``d`` is exactly opposite ``h`` the turn
    goes to the left in the horizontal plane.
    """
    n = h.shape[0]
    out = np.empty((n, 3))
    for i in prange(n):
        c = h[i, 0] * d[i, 0] + h[i, 1] * d[i, 1] + h[i, 2] * d[i, 2]
        c = min(max(c, -1.0), 1.0)
        ang = np.arccos(c)
        if ang <= max_angle:
            for k in range(3):
                out[i, k] = d[i, k]
            continue
        # unit vector in the plane of h and d, perpendicular to h
        px = d[i, 0] - c * h[i, 0]
        py = d[i, 1] - c * h[i, 1]
        pz = d[i, 2] - c * h[i, 2]
        pn = np.sqrt(px * px + py * py + pz * pz)
        if pn < 1e-12:
            px, py, pz = -h[i, 1], h[i, 0], 0.0
            pn = np.sqrt(px * px + py * py)
            if pn < 1e-12:
                px, py, pz, pn = 1.0, 0.0, 0.0, 1.0
        ca = np.cos(max_angle)
        sa = np.sin(max_angle)
        out[i, 0] = ca * h[i, 0] + sa * px / pn
        out[i, 1] = ca * h[i, 1] + sa * py / pn
        out[i, 2] = ca * h[i, 2] + sa * pz / pn
    return out


def couzin_direction(pos, vdir, heading, length, nbr, cfg, normals, tau, extra=None, cruise=None):
    """The Couzin step for one group: new direction (N, 3), unit.

    Parameters
    ----------
    pos : (N, 3) m.   vdir : (N, 3) unit direction of travel.   heading : (N, 3) unit.
    length : (N,) m.   nbr : NeighbourList with the blind sector applied.
    cfg : behaviours.config.CouzinConfig.
    normals : (N, 3) standard normals (noise), drawn by the caller.
    tau : float, s, the behaviour period.
    extra : (N, 3) m/s, optional steering (flee, world avoidance) added to
        ``cruise·d`` before the turn limit.   cruise : (N,) m/s.
    """
    d = zonal_direction(pos, vdir, length, nbr.index, nbr.count, cfg.repulsion, cfg.orientation_width,
                        cfg.attraction_width)
    if cfg.noise > 0.0:
        d = perturb(d, normals, cfg.noise)
    if extra is not None:
        v = d * cruise[:, None] + extra
        n = np.linalg.norm(v, axis=1, keepdims=True)
        d = np.where(n > 0.0, v / np.where(n > 0.0, n, 1.0), d)
    return limit_turn(np.ascontiguousarray(heading, dtype=np.float64), d, np.radians(cfg.turn_rate) * tau)
