"""Swim-mode controllers: from commands to backbone angles θ_i(t), all fish at once.

Every shape is one sum (Gates §3):

    θ_i = w·a·θ_wave,i(φ) + b·B·c_i + κ·s_i

- θ_wave is the travelling wave atan(∂F/∂x) of F = A(s)·sin(2π s/λ − φ),
  with a continuous phase φ = ∫2πf dt, so frequency changes never jump;
- c_i is the cumulative bend of the user's maximum-bend shape (turn or
  rapid start) of head-to-tail bend B, and b(t) ∈ [−1, 1] its share;
- κ is the curvature bias of gentle cruising turns (1/L).

The weights a (amplitude), w (wave share), b (bend) and κ all move by
smoothsteps or rate limits, so mode changes blend and no angle jumps.

Controller state is one float array ``ctl`` (N, NCTL) with the named
columns below, so it is checkpointed and permuted as a whole.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .body import clamp_joints
from .commands import RAPID_START, STEADY, TURN

# ctl columns
(PHASE, FREQ, AMP, SPEED_I, MODE, STAGE, T, T_END, B0, B1, W0, W1, TARGET, STROKES, BURST, BIAS, BEND, WAVE, SIDE, YAW0,
 YAW_SUM, YAW_N, FADE0) = range(23)
NCTL = 23

# species parameter vector
(P_AMP, P_LAMBDA, P_FMAX, P_FRATE, P_ATIME, P_SLIP, P_SGAIN, P_MAXBIAS, P_TBEND, P_TBT, P_TST, P_TTOL, P_TWAVE,
 P_RBEND, P_RS1, P_RS2, P_RRET, P_RBURST, P_RBT, P_MAXPITCH, P_PRATE, P_RMIN, P_TRECOIL, P_RBAMP, P_SPGAIN) = range(25)
NPAR = 25

from .vocabulary import EVENT_NONE, EVENT_RAPID, EVENT_TURN  # noqa: E402  (codes the kernels write)

MAX_STROKES = 6
TURN_FULL = np.pi / 2  # heading error that calls for a full-strength bend


def species_parameters(body) -> np.ndarray:
    """Pack a :class:`school.species.Body` into the controller's parameter vector."""
    g, t, r, c = body.gait, body.turn, body.rapid_start, body.climb
    p = np.zeros(NPAR)
    p[P_AMP] = body.amplitude
    p[P_LAMBDA] = body.wavelength
    p[P_FMAX] = g.max_frequency
    p[P_FRATE] = g.frequency_rate
    p[P_ATIME] = g.amplitude_time
    p[P_SLIP] = g.slip
    p[P_SGAIN] = g.speed_gain
    p[P_SPGAIN] = g.speed_p_gain
    p[P_MAXBIAS] = g.max_bias
    p[P_TBEND] = np.radians(t.bend)
    p[P_TBT] = t.bend_time
    p[P_TST] = t.straighten_time
    p[P_TTOL] = np.radians(t.tolerance)
    p[P_TWAVE] = t.wave
    p[P_TRECOIL] = t.recoil
    p[P_RBEND] = np.radians(r.bend)
    p[P_RMIN] = r.min_bend / r.bend
    p[P_RS1] = r.stage1_time
    p[P_RS2] = r.stage2_time
    p[P_RRET] = r.return_stroke
    p[P_RBURST] = r.burst_frequency
    p[P_RBT] = r.burst_time
    p[P_RBAMP] = r.burst_amplitude
    p[P_MAXPITCH] = np.radians(c.max_pitch)
    p[P_PRATE] = np.radians(c.pitch_rate)
    return p


@njit(cache=True, inline="always")
def _smooth(x):
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    return x * x * (3.0 - 2.0 * x)


@njit(cache=True, inline="always")
def _wrap(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


@njit(cache=True, inline="always")
def _ramp(c, t_end, b1, w1):
    """Start a smooth move of bend share b and wave share w over t_end seconds."""
    c[B0] = c[BEND]
    c[B1] = b1
    c[W0] = c[WAVE]
    c[W1] = w1
    c[T] = 0.0
    c[T_END] = t_end


@njit(cache=True, inline="always")
def _start_stroke(c, err, strength, p, length):
    """One turn stroke: bend toward the side of the error, sized by it."""
    mag = strength * min(1.0, max(0.25, abs(err) / TURN_FULL))
    side = 1.0 if err >= 0.0 else -1.0
    c[SIDE] = side
    c[STAGE] = 1.0
    c[STROKES] += 1.0
    _ramp(c, p[P_TBT] * length * max(mag, 0.3), side * mag, p[P_TWAVE])


@njit(cache=True, parallel=True)
def control(ctl, theta, yaw, pitch, q, length, amp_scale, alive,
            c_mode, c_speed, c_freq, c_turn, c_escape, c_climb, c_strength, c_bias,
            p, env, denv, s_mid, turn_w, rs_w, flex, dt, event_kind, event_value):
    """Advance every fish's controller by dt and write its new angles.

    ctl (N, NCTL); theta (N, n) rad, output; yaw, pitch (N,) rad (pitch is
    advanced here toward the climb command); q (N,3) planar velocities (U_x, U_y, Ω); length (N,) m;
    amp_scale (N,) each fish's tail-amplitude factor (gait variation);
    alive (N,) bool; c_* the command arrays (N,); p (NPAR,) species
    parameters; env, denv, s_mid (n,) wave envelope, its slope and segment
    midpoints; turn_w, rs_w (n,) joint shares of the turn and rapid-start
    bends (entry i is the joint ahead of segment i; entry 0 unused, the rest
    sum to 1); flex the flexibility limit (rad), applied to every shape here;
    event_kind (N,) int8 and event_value (N,) outputs.
    """
    n_fish, n = theta.shape
    k_wave = 2.0 * np.pi / p[P_LAMBDA]
    for f in prange(n_fish):
        c = ctl[f]
        L = length[f]
        event_kind[f] = EVENT_NONE
        event_value[f] = 0.0
        mode = int(c[MODE])
        req = c_mode[f] if alive[f] else STEADY

        # --- requests
        if req == RAPID_START and mode != RAPID_START:
            err = _wrap(c_escape[f] - yaw[f])
            side = 1.0 if err >= 0.0 else -1.0
            # The heading change of a C-start grows faster than its bend: a bend
            # of min share turns little, the full bend turns about 180°.
            mag = c_strength[f] * (p[P_RMIN] + (1.0 - p[P_RMIN]) * min(abs(err) / np.pi, 1.0))
            # A turn in progress hands its bend over: it fades out during stage 1.
            c[FADE0] = c[BEND] if mode == TURN else 0.0
            c[BEND] = 0.0
            c[MODE] = RAPID_START
            c[STAGE] = 1.0
            c[TARGET] = c_escape[f]
            c[SIDE] = side
            c[STROKES] = 0.0
            _ramp(c, p[P_RS1] * L, side * mag, 0.0)
            mode = RAPID_START
            event_kind[f] = EVENT_RAPID
            event_value[f] = c_escape[f]
        elif req == TURN and mode == STEADY:
            c[MODE] = TURN
            c[TARGET] = yaw[f] + c_turn[f]
            c[STROKES] = 0.0
            c[YAW0] = yaw[f]
            _start_stroke(c, c_turn[f], c_strength[f], p, L)
            mode = TURN
            event_kind[f] = EVENT_TURN
            event_value[f] = c_turn[f]
        elif req == TURN and mode == TURN:
            c[TARGET] = yaw[f] + c_turn[f]

        # --- manoeuvre stages
        if mode != STEADY:
            c[T] += dt
            x = _smooth(c[T] / c[T_END])
            c[BEND] = c[B0] + (c[B1] - c[B0]) * x
            c[WAVE] = c[W0] + (c[W1] - c[W0]) * x
            done = c[T] >= c[T_END]
            stage = int(c[STAGE])
            if mode == TURN:
                # Stages: 1 bend, 2 hold, 3 straighten, 4 settle for one beat.
                err = _wrap(c[TARGET] - yaw[f])
                if stage == 1 and done:
                    c[STAGE] = 2.0  # hold the bend until the heading is nearly reached
                    _ramp(c, 1e9, c[BEND], c[WAVE])
                    c[YAW0] = yaw[f]
                elif stage == 2:
                    # Straightening gives back part of the bend's heading (recoil), so
                    # hold the bend until the heading is past the target by that much.
                    rate = (yaw[f] - c[YAW0]) / dt
                    c[YAW0] = yaw[f]
                    t_st = p[P_TST] * L * max(abs(c[BEND]), 0.3)
                    reached = err * c[SIDE] <= -p[P_TRECOIL] * abs(c[BEND]) * p[P_TBEND]
                    stalled = c[T] > 8.0 * p[P_TBT] * L and abs(rate) * t_st < 0.2 * abs(err)
                    if reached or stalled or c[T] > 40.0 * p[P_TBT] * L:
                        c[STAGE] = 3.0
                        _ramp(c, t_st, 0.0, 1.0)
                elif stage == 3 and done:
                    # Judge the heading by its mean over one tail beat (the beat swings
                    # the yaw by several degrees), after one beat to let the recoil pass.
                    c[STAGE] = 4.0
                    c[YAW_SUM] = 0.0
                    c[YAW_N] = 0.0
                    _ramp(c, 2.0 / max(c[FREQ], 1.0), 0.0, 1.0)
                elif stage == 4:
                    if c[T] >= 0.5 * c[T_END]:
                        c[YAW_SUM] += yaw[f]
                        c[YAW_N] += 1.0
                    if done:
                        err = _wrap(c[TARGET] - c[YAW_SUM] / c[YAW_N])
                        if abs(err) > p[P_TTOL] and c[STROKES] < MAX_STROKES:
                            _start_stroke(c, err, c_strength[f], p, L)
                        else:
                            c[MODE] = STEADY
                            c[STAGE] = 0.0
            else:  # rapid start: 1 bend into the C, 2 return stroke, 3 recover into the burst
                if done and stage == 1:
                    c[STAGE] = 2.0
                    c[FADE0] = 0.0
                    _ramp(c, p[P_RS2] * L, -c[BEND] * p[P_RRET], 0.0)
                elif done and stage == 2:
                    c[STAGE] = 3.0
                    c[BURST] = 1.0
                    c[FREQ] = p[P_RBURST]
                    c[AMP] = 1.0
                    _ramp(c, p[P_RS1] * L, 0.0, 1.0)
                elif done and stage == 3:
                    err = _wrap(c[TARGET] - yaw[f])
                    if abs(err) > p[P_TTOL]:
                        # Finish the escape heading by feedback.
                        c[MODE] = TURN
                        c[STROKES] = 0.0
                        c[YAW0] = yaw[f]
                        _start_stroke(c, err, 1.0, p, L)
                    else:
                        c[MODE] = STEADY
                        c[STAGE] = 0.0

        mode = int(c[MODE])  # a manoeuvre may have handed over to another this step

        # --- tail-beat frequency: speed controller or direct
        if not alive[f]:
            f_target = 0.0
            c[SPEED_I] = 0.0
        elif np.isnan(c_speed[f]):
            f_target = c_freq[f]
        else:
            # PI on the speed error in BL/s, fed forward by the expected slip
            surge = np.cos(yaw[f]) * q[f, 0] + np.sin(yaw[f]) * q[f, 1]
            err_u = (c_speed[f] - surge) / L
            f_ff = c_speed[f] / (p[P_SLIP] * p[P_LAMBDA] * L)
            f_target = f_ff + p[P_SPGAIN] * err_u + c[SPEED_I]
            # integrate only near the target and inside the limits, so the slow
            # rise from rest does not wind the integral up
            if abs(err_u) < 0.25 and (0.0 < f_target < p[P_FMAX] or f_target * err_u < 0.0):
                c[SPEED_I] += p[P_SGAIN] * err_u * dt
        if c[BURST] > 0.0:
            f_target = max(f_target, p[P_RBURST] * c[BURST])
            c[BURST] = max(0.0, c[BURST] - dt / max(p[P_RBT], 1e-9))
        f_target = min(max(f_target, 0.0), p[P_FMAX])
        step = p[P_FRATE] * dt
        c[FREQ] += min(max(f_target - c[FREQ], -step), step)
        c[PHASE] = (c[PHASE] + 2.0 * np.pi * c[FREQ] * dt) % (2.0 * np.pi)
        a_target = 1.0 if f_target > 0.05 else 0.0
        c[AMP] += (a_target - c[AMP]) * min(1.0, dt / p[P_ATIME])

        # --- curvature bias, rate-limited to one max_bias per second
        b_target = 0.0
        if alive[f] and mode == STEADY:
            b_target = min(max(c_bias[f], -p[P_MAXBIAS]), p[P_MAXBIAS])
        db = p[P_MAXBIAS] * dt * 2.0
        c[BIAS] += min(max(b_target - c[BIAS], -db), db)

        # --- pitch toward the climb command, within limits
        climb = min(max(c_climb[f], -p[P_MAXPITCH]), p[P_MAXPITCH]) if alive[f] else 0.0
        dp = p[P_PRATE] * dt
        pitch[f] += min(max(climb - pitch[f], -dp), dp)

        # --- angles: the wave plus the bend accumulated joint by joint
        a = c[AMP] * c[WAVE] * p[P_AMP] * amp_scale[f] * (1.0 + (p[P_RBAMP] - 1.0) * c[BURST])
        turn_share = c[BEND]
        rs_share = 0.0
        if mode == RAPID_START:
            rs_share = c[BEND]
            turn_share = 0.0
            if int(c[STAGE]) == 1:
                turn_share = c[FADE0] * (1.0 - _smooth(c[T] / c[T_END]))
        # sin/cos of the wave's argument k·s_i − φ, advanced segment to segment
        # by the angle-addition rule (the midpoints are evenly spaced)
        arg0 = k_wave * s_mid[0] - c[PHASE]
        sn = np.sin(arg0)
        cs = np.cos(arg0)
        step_s = np.sin(k_wave / n)
        step_c = np.cos(k_wave / n)
        acc = 0.0
        for i in range(n):
            if i > 0:
                acc += p[P_TBEND] * turn_share * turn_w[i] + p[P_RBEND] * rs_share * rs_w[i]
                sn, cs = sn * step_c + cs * step_s, cs * step_c - sn * step_s
            slope = a * (denv[i] * sn + env[i] * k_wave * cs)
            theta[f, i] = np.arctan(slope) + acc + c[BIAS] * s_mid[i]
        clamp_joints(theta[f], flex)
