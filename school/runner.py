"""The run loop shared by ``school run`` and the Python API.

>>> from school.runner import run
>>> summary = run("configs/single_fish.toml", "runs/single_fish.h5")   # doctest: +SKIP
>>> summary = run(None, "runs/single_fish.h5", resume=True)             # doctest: +SKIP

One step of the loop: reset last step's one-shot commands, let the behaviour
engine write commands, fire the script entries due, step the physics,
collect events; at a frame's step record it; at checkpoint intervals store
the full state. SIGINT and SIGTERM set a flag checked every step: the loop
stops, stores a checkpoint and closes the file cleanly. A non-finite state
closes the file (every earlier frame kept) and raises
:class:`~school.errors.NonFiniteStateError`.
"""

from __future__ import annotations

import math
import os
import signal
import threading
import time as _time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from .config import Scenario, Species, load_config, parse_config
from .errors import NonFiniteStateError, SchoolError
from .io import checkpoint as ckpt
from .io.writer import Recorder, SpeciesMeta
from .timing import NULL_TIMER


@dataclass
class RunSummary:
    """What a run did.

    Attributes
    ----------
    path : Path
    frames : int
        Frames in the file.
    steps : int
        Physics steps of the state at the end.
    sim_time : float
        s.
    wall_time : float
        s spent in this call.
    fish_steps_per_s : float
        Fish·steps per wall-clock second of this call.
    events : dict
        Events per kind name, in the file.
    stop_reason : str
    completed : bool
        The run reached ``simulation.duration``.
    interrupted : bool
        Stopped by SIGINT or SIGTERM (the CLI then exits 130).
    """

    path: Path
    frames: int
    steps: int
    sim_time: float
    wall_time: float
    fish_steps_per_s: float
    events: dict = field(default_factory=dict)
    stop_reason: str = "completed"
    completed: bool = True
    interrupted: bool = False

    def text(self) -> str:
        ev = ", ".join(f"{k} {v}" for k, v in self.events.items() if v) or "none"
        return (f"{self.stop_reason}: {self.frames} frames, t = {self.sim_time:.4g} s in {self.wall_time:.3g} s wall "
                f"({self.fish_steps_per_s:.3g} fish·steps/s); events: {ev}; wrote {self.path}")


def species_meta(sp: Species, group) -> SpeciesMeta:
    """Static appearance data of one group for the run file (profile scaled, fins in L units)."""
    from .body import FIN_NAMES

    fins = [(k, getattr(sp.fins, k)) for k in FIN_NAMES if getattr(sp.fins, k) is not None]
    n = int(group.n)
    color = np.broadcast_to(np.asarray(sp.base_color(), np.float32), (n, 3))
    bb = np.asarray(group.backbone)
    return SpeciesMeta(
        name=sp.name, n=n, points=int(bb.shape[1]), role=sp.role, body=sp.body, propulsion=sp.propulsion,
        segments=sp.segments, length=np.asarray(group.length, np.float64), color=color,
        profile_s=np.asarray(sp.profile.s), profile_half_width=np.asarray(sp.profile.half_width) * sp.profile.width_scale,
        profile_depth=np.asarray(sp.profile.depth) * sp.profile.depth_scale,
        fin_names=tuple(k for k, _ in fins), fin_position=np.array([f.position for _, f in fins]),
        fin_area=np.array([f.area for _, f in fins]), fin_span=np.array([f.span for _, f in fins]),
    )


class _Stop:
    """Signal flag: SIGINT/SIGTERM ask the loop to stop at the end of the step."""

    def __init__(self):
        self.signal: int | None = None

    def __call__(self, signum, frame):
        if self.signal is not None and signum == signal.SIGINT:  # a second Ctrl-C: stop at once
            raise KeyboardInterrupt
        self.signal = signum


@contextmanager
def _signals(stop: _Stop):
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    for s in old:
        signal.signal(s, stop)
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


class _Progress:
    """tqdm bar of simulated time with fish·steps/s; updated at most 5 times a second."""

    def __init__(self, enabled: bool, total: float, start: float, n_fish: int):
        self.bar = None
        self.n_fish = n_fish
        self.last = _time.monotonic()
        self.t_last = start
        self.steps_last = 0
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=round(total, 6), initial=round(start, 6), unit="s", unit_scale=False,
                            desc="simulated", dynamic_ncols=True, leave=True,
                            bar_format="{desc} {n:.3f}/{total:.3f} s |{bar}| {percentage:3.0f}% "
                                       "[{elapsed}<{remaining}{postfix}]")

    def update(self, t: float, steps: int, force: bool = False) -> None:
        if self.bar is None:
            return
        now = _time.monotonic()
        if not force and now - self.last < 0.2:
            return
        rate = (steps - self.steps_last) * self.n_fish / max(now - self.last, 1e-9)
        self.bar.set_postfix_str(f"{rate:.3g} fish·steps/s", refresh=False)
        self.bar.update(round(t - self.t_last, 6))
        self.t_last, self.last, self.steps_last = t, now, steps

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _open_resume(path: Path):
    """The run to continue: (open Run, state, frames, step, events) of its newest valid checkpoint."""
    from .io.reader import open_run

    run = open_run(path)  # clear error for a foreign or broken file
    st = run.status
    if st["closed_cleanly"] and st["stop_reason"] == "completed":
        n, t = run.n_frames, run.duration
        run.close()
        raise SchoolError(f"{path}: the run is already complete ({n} frames, t = {t:g} s); nothing to resume "
                          "(allowed: a run that was interrupted or killed)")
    slot = ckpt.latest_slot(run.f, max_frames=run.n_frames)
    if slot is None:
        run.close()
        raise SchoolError(f"{path}: no checkpoint to resume from (allowed: a run file written by `school run`)")
    g, meta = slot
    try:
        state = ckpt.read_slot(g, meta)
    except (OSError, KeyError, ValueError, EOFError) as exc:
        run.close()
        raise SchoolError(f"{path}: /checkpoint: cannot be read ({exc}); the file is corrupt") from None
    n_events = min(int(meta[3]), run.f["events/time"].shape[0])
    return run, state, int(meta[1]), int(meta[2]), n_events


def _check_frame(groups, time: float) -> None:
    """Stop on any non-finite recorded quantity, before it reaches the file (every step)."""
    for g in groups:
        # a point agent's backbone is drawn from its (checked) position and heading
        derived = getattr(g, "kind", "swimmer") == "point"
        for what in ("position", "velocity", "heading") + (() if derived else ("backbone",)):
            a = np.asarray(getattr(g, what))
            if np.isfinite(a.sum()):  # one reduction; only a bad frame pays for the search
                continue
            ok = np.isfinite(a.reshape(a.shape[0], -1)).all(axis=1)
            if not ok.all():
                raise NonFiniteStateError(g.name, int(np.flatnonzero(~ok)[0]), time, what)


def run(config: Scenario | str | Path | None, out: str | Path | None = None, resume: bool = False,
        progress: bool = True, *, overrides: list[str] | tuple[str, ...] = (), seed: int | None = None,
        flush_seconds: float = 0.5, max_wall: float | None = None, stop_at: float | None = None,
        timer=None) -> RunSummary:
    """Simulate a scenario and write its run file.

    Parameters
    ----------
    config : Scenario, str, Path or None
        A validated scenario or a TOML path (then ``overrides`` and ``seed`` apply).
        Ignored when ``resume`` is true.
    out : str or Path, optional
        Run file; default ``runs/<config stem>.h5``. With ``resume``, the file to continue.
    resume : bool
        Continue ``out`` from its last checkpoint.
    progress : bool
        Show a tqdm bar on stderr.
    overrides : list of str
        ``--set`` items.
    seed : int, optional
        Replaces ``simulation.seed``.
    flush_seconds : float
        Longest wall time between flushes of the file, s.
    max_wall : float, optional
        Stop cleanly (as on SIGINT) after this many wall seconds; ``resume`` continues.
    stop_at : float, optional
        Stop cleanly (as on SIGINT) at this simulated time, s; ``resume`` continues
        to ``simulation.duration``.
    timer : school.timing.PhaseTimer, optional
        Collects the wall time of each phase of the step (benchmarks).

    Returns
    -------
    RunSummary

    Raises
    ------
    SchoolError
        Bad config or file. ``NonFiniteStateError`` (a SchoolError) after
        closing the file when a fish's state becomes non-finite.
    """
    from .scenario import build

    if not 0 < flush_seconds <= 1.0:
        raise SchoolError(f"--flush: {flush_seconds:g} s (allowed: 0 < flush <= 1 s, so a killed run loses at most "
                          "one second of frames)")
    old = None
    if resume:
        if out is None:
            raise SchoolError("--resume: give the run file to continue (allowed: school run --resume RUN.h5)")
        out = Path(out)
        old, state, frames0, step0, events0 = _open_resume(out)
        cfg = old.config
    else:
        if isinstance(config, Scenario):
            cfg = config
            stem = "run"
        elif config is None:
            raise SchoolError("run: give a config file (allowed: school run CONFIG)")
        else:
            cfg = load_config(config, overrides, seed)
            stem = Path(config).stem
        if seed is not None and isinstance(config, Scenario):
            data = cfg.model_dump(mode="json", exclude_none=True)
            data["simulation"]["seed"] = seed
            cfg = parse_config(data)
        out = Path(out) if out is not None else Path("runs") / f"{stem}.h5"

    scene = build(cfg)
    tm = NULL_TIMER if timer is None else timer
    scene.sim.timer = tm
    if scene.behaviour is not None:
        scene.behaviour.timer = tm
    if resume:
        try:
            scene.load_state(state)
        except (KeyError, ValueError) as exc:
            old.close()
            raise SchoolError(f"{out}: the checkpoint does not match the config ({exc})") from None
    sim, groups = scene.sim, scene.groups
    metas = [species_meta(sp, g) for sp, g in zip(scene.species, groups)]
    from .simulation import EVENT_NAMES

    target = out.with_name(out.name + ".resume") if resume else out
    rec = Recorder(target, cfg.to_toml(), cfg.simulation.seed, cfg.simulation.dt, metas, scene.state_dict(),
                   observables=scene.observables(), event_names=EVENT_NAMES, flush_seconds=flush_seconds,
                   compression=cfg.simulation.compression)
    if resume:
        try:
            rec.copy_frames(old.f, frames0, events0)
        finally:
            old.close()
        rec.f.flush()
        os.replace(target, out)
        rec.path = out
    rec.start()
    if not resume:
        _check_frame(groups, 0.0)
        rec.record(0, 0.0, groups)
    rec.checkpoint(scene.state_dict(), sim.step_index)

    total = scene.total_steps
    if stop_at is not None and not stop_at >= 0:
        raise SchoolError(f"--stop-at: {stop_at} is not a time (allowed: >= 0 s)")
    stop_step = total if stop_at is None else min(total, int(math.floor(stop_at / cfg.simulation.dt + 1e-9)))
    k_next = rec.n_frames
    next_frame_step = scene.frame_step(k_next)
    ck_every = max(1, int(round(cfg.simulation.checkpoint_interval / cfg.simulation.dt)))
    next_ck = sim.step_index + ck_every
    n_fish = sum(int(g.n) for g in groups)
    stop = _Stop()
    bar = _Progress(progress, total * cfg.simulation.dt, sim.time, n_fish)
    wall0 = _time.monotonic()
    steps0 = sim.step_index
    reason = "completed"
    half_step = interrupted = False
    try:
        with _signals(stop), tm("other"):  # what the marked phases inside leave: the loop itself
            while sim.step_index < total:
                if stop.signal is not None:
                    reason = f"interrupted by {signal.Signals(stop.signal).name}"
                    interrupted = True
                    break
                if max_wall is not None and _time.monotonic() - wall0 > max_wall:
                    reason = f"stopped after {max_wall:g} s of wall time"
                    break
                if sim.step_index >= stop_step:
                    reason = f"stopped at t = {sim.time:g} s"
                    break
                t0 = sim.time
                bev = scene.pre_step()
                sim.step()
                with tm("checks"):
                    _check_frame(groups, sim.time)  # the body checks its pose; this also covers backbones
                for gi, g in enumerate(groups):
                    ek = g.event_kind
                    if ek.max() >= 0:
                        idx = np.flatnonzero(ek >= 0)
                        rec.add_events(t0, gi, idx, ek[idx], g.event_value[idx])
                if bev is not None:
                    _behaviour_events(rec, bev, groups, t0)
                if sim.step_index == next_frame_step:
                    with tm("recording"):
                        rec.record(sim.step_index, sim.time, groups)
                        k_next += 1
                        next_frame_step = scene.frame_step(k_next)
                        if sim.step_index >= next_ck:
                            rec.checkpoint(scene.state_dict(), sim.step_index)
                            next_ck = sim.step_index + ck_every
                else:
                    with tm("recording"):
                        rec.tick()
                bar.update(sim.time, sim.step_index - steps0)
    except NonFiniteStateError as exc:
        bar.close()
        rec.close(f"stopped: {exc}")
        raise
    except KeyboardInterrupt:  # a second Ctrl-C, mid-step: keep the last good checkpoint
        reason = "interrupted twice (resumes from the last checkpoint)"
        half_step = interrupted = True
    except BaseException:
        bar.close()
        rec.close("crashed")
        raise
    bar.update(sim.time, sim.step_index - steps0, force=True)
    bar.close()
    if reason != "completed" and not half_step:
        rec.checkpoint(scene.state_dict(), sim.step_index)
    rec.close(reason)
    wall = _time.monotonic() - wall0
    from .io.reader import open_run

    with open_run(out, check=False) as r:  # just written and closed by us
        counts = r.event_counts()
        frames = r.n_frames
    return RunSummary(path=out, frames=frames, steps=sim.step_index, sim_time=sim.time, wall_time=wall,
                      fish_steps_per_s=(sim.step_index - steps0) * n_fish / max(wall, 1e-9), events=counts,
                      stop_reason=reason, completed=reason == "completed", interrupted=interrupted)


def _behaviour_events(rec: Recorder, events, groups, t0: float) -> None:
    """Record the behaviour engine's events: an object or dict of equal-length arrays
    ``time``, ``species`` (group index), ``fish``, ``kind`` (code of EVENT_NAMES), ``value``."""
    if events is None or (isinstance(events, (list, tuple)) and not events):
        return
    get = events.get if isinstance(events, dict) else (lambda k, d=None: getattr(events, k, d))
    fish = np.atleast_1d(np.asarray(get("fish", ()), np.int64))
    if fish.size == 0:
        return
    n = fish.shape[0]
    kind = np.broadcast_to(np.asarray(get("kind"), np.int64), (n,))
    # turn and rapid-start events come from the bodies (when the manoeuvre starts), not from the request
    from .simulation import EVENT_NAMES

    keep = ~np.isin(kind, [EVENT_NAMES.index(k) for k in _BODY_EVENTS])
    if not keep.any():
        return
    col = lambda v: np.broadcast_to(np.asarray(v), (n,))[keep]  # noqa: E731
    rec.add_events(col(get("time", t0)), col(get("species")), fish[keep], kind[keep], col(get("value", 0.0)))


_BODY_EVENTS = ("turn_start", "rapid_start")  # written by the controllers


__all__ = ["run", "RunSummary", "species_meta"]
