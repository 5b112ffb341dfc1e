"""The run loop shared by ``school run`` and the Python API.

>>> from school.runner import run
>>> summary = run("configs/single_fish.toml", "runs/single_fish.h5")   # doctest: +SKIP
>>> summary = run(None, "runs/single_fish.h5", resume=True)             # doctest: +SKIP

A run is set-up (:func:`_start`: a fresh stage and frame 0, or a resumed one
continuing its file), the loop (:func:`_loop`: ``stage.step()`` then
``recording.after_step(events)`` until the :class:`_Until` policy says stop)
and the finish (:func:`_finish`: a last checkpoint, the file closed clean, a
summary). SIGINT and SIGTERM set a flag checked every step: the loop stops,
stores a checkpoint and closes the file cleanly. A non-finite state closes the
file (every earlier frame kept) and raises
:class:`~school.errors.NonFiniteStateError`.

The output is checked and locked before the stage is built
(:mod:`school.io.outputs`, :mod:`school.io.lock`): an existing file needs
``overwrite``, an input never becomes the output, a second writer is refused.
A write the OS refuses (a full disk, a file too large) ends the run with a
:class:`~school.errors.WriteError`; the file keeps every flushed frame. A
resume writes ``RUN.h5.resume`` beside the original and replaces it only once
that holds every kept frame and a checkpoint, so a failed resume leaves the
original as it was and nothing else.
"""

from __future__ import annotations

import math
import os
import signal
import sys
import threading
import time as _time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from .config import Scenario, load_config, parse_config
from .errors import NonFiniteStateError, SchoolError, WriteError, os_message
from .io import checkpoint as ckpt
from .io.lock import WriterLock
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
    capped : dict
        Per swimming species, the fish·steps of this call in which the dynamics'
        impulse guard acted (:mod:`school.dynamics`; 0 in ordinary runs).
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
    capped: dict = field(default_factory=dict)

    def text(self) -> str:
        ev = ", ".join(f"{k} {v}" for k, v in self.events.items() if v) or "none"
        cap = ", ".join(f"{k} {v} fish·steps" for k, v in self.capped.items() if v) or "never acted"
        return (f"{self.stop_reason}: {self.frames} frames, t = {self.sim_time:.4g} s in {self.wall_time:.3g} s wall "
                f"({self.fish_steps_per_s:.3g} fish·steps/s); events: {ev}; impulse guard: {cap}; wrote {self.path}")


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


def _open_resume(path: Path, given: Scenario | None = None):
    """The run to continue: (open Run, state, frames, step, events) of its newest intact checkpoint.

    ``given``: the config passed with ``--resume``, which must equal the file's. A damaged slot, or
    one that needs data past the end of a truncated file, is skipped for the other (one line on stderr).
    """
    from .io.reader import open_run

    run = open_run(path, truncated=True)  # clear error for a foreign or broken file
    try:
        return (run,) + _intact_checkpoint(run, given)
    except BaseException:
        run.close()
        raise


def _intact_checkpoint(run, given: Scenario | None) -> tuple:
    """(state, frames, step, events) of the newest slot of ``run`` that reads back whole."""
    path, st = run.path, run.status
    cfg = run.config
    if given is not None and (diff := _difference(given, cfg)) is not None:
        key, a, b = diff
        raise SchoolError(f"{path}: {key} = {a!r} in the given config, {b!r} in the run file; a resume "
                          "continues the run's own config (allowed: the same config, or none)")
    if st["closed_cleanly"] and st["stop_reason"] == "completed" and run.cut is None:
        n, t = run.n_frames, run.duration
        raise SchoolError(f"{path}: the run is already complete ({n} frames, t = {t:g} s); nothing to resume "
                          "(allowed: a run that was interrupted or killed)")
    slots = ckpt.valid_slots(run.f, max_frames=run.n_frames)
    if not slots:
        raise SchoolError(f"{path}: no checkpoint to resume from (allowed: a run file written by `school run`)")
    dt = cfg.simulation.dt
    skipped = []
    for g, meta in slots:
        name = f"{g.name.rsplit('/', 1)[-1]} (t = {int(meta[2]) * dt:g} s)"
        if run.short and (cut := _slot_past_end(run, g, meta)) is not None:
            skipped.append(f"checkpoint {name} needs {cut}, past the end of the truncated file")
            continue
        try:
            state = ckpt.read_slot(g, meta)
        except (ckpt.DamagedCheckpoint, OSError, RuntimeError, ValueError) as exc:
            skipped.append(f"checkpoint {name} is damaged ({str(exc).splitlines()[0] if str(exc) else exc!r})")
            continue
        if skipped:
            print(f"school: {path}: {skipped[0]}; resuming from checkpoint {name}", file=sys.stderr)
        n_events = min(int(meta[3]), run.f["events/time"].shape[0])
        return state, int(meta[1]), int(meta[2]), n_events
    raise SchoolError(f"{path}: no intact checkpoint to resume from: {'; '.join(skipped)} "
                      "(allowed: a run file with an intact checkpoint)")


def _slot_past_end(run, g, meta) -> str | None:
    """What a resume from slot ``g`` of a truncated run would read past its end (see ``integrity.past_end``)."""
    from .io.integrity import past_end

    try:
        needs = ckpt.needs(run.f, g, meta)
    except (OSError, RuntimeError, KeyError, ValueError):  # metadata past the end, failing fast
        return "the file's structure"
    return past_end(run.f, run.extent.size, needs)


def _difference(a: Scenario, b: Scenario):
    """The first key where two configs differ: (key, value in a, value in b), or None.

    dt, the species and their counts come first: they decide whether a stored state fits at all.
    """
    da, db = a.resolved().model_dump(mode="json"), b.resolved().model_dump(mode="json")
    first = [("simulation.dt", da["simulation"]["dt"], db["simulation"]["dt"]),
             ("species", [sp["name"] for sp in da["species"]], [sp["name"] for sp in db["species"]])]
    first += [(f"species.{i}.count", x["count"], y["count"]) for i, (x, y) in enumerate(zip(da["species"],
                                                                                           db["species"]))]
    for key, x, y in first:
        if x != y:
            return key, x, y
    return _walk_difference(da, db, "")


def _walk_difference(x, y, key: str):
    if isinstance(x, dict) and isinstance(y, dict):
        for k in list(x) + [k for k in y if k not in x]:
            d = _walk_difference(x.get(k, "(none)"), y.get(k, "(none)"), f"{key}.{k}" if key else k)
            if d is not None:
                return d
        return None
    if isinstance(x, list) and isinstance(y, list) and len(x) == len(y):
        for i, (u, v) in enumerate(zip(x, y)):
            d = _walk_difference(u, v, f"{key}.{i}")
            if d is not None:
                return d
        return None
    return None if x == y else (key, x, y)


def _start(config, out, resume: bool, overrides, seed, flush_seconds: float, timer, overwrite: bool = False):
    """Set-up: the stage and its recording, fresh (frame 0 written) or resumed (frames copied, state loaded).

    The output is checked and locked before the stage is built; on any failure here a file this call
    created is removed (and a resumed original is left as it was).
    """
    if resume:
        if out is None:
            raise SchoolError("--resume: give the run file to continue (allowed: school run --resume RUN.h5)")
        return _start_resumed(config, Path(out), overrides, seed, flush_seconds, timer)
    from .io.outputs import check_output
    from .recording import Recording

    cfg, stem = _scenario(config, overrides, seed)
    out = Path(out) if out is not None else Path("runs") / f"{stem}.h5"
    check_output(out, inputs=[config] if isinstance(config, (str, Path)) else [], overwrite=overwrite, create=True)
    lock = WriterLock.create(out, overwrite=overwrite)
    recording = None
    try:
        stage = _stage(cfg, timer)
        stage.sim.check_finite()  # a bad initial state never reaches the file
        recording = Recording(stage, out, flush_seconds=flush_seconds, lock=lock)
        recording.start()
        recording.record_initial()
        recording.checkpoint()
    except BaseException:
        if recording is not None:
            recording.recorder.abandon()
        lock.release(remove=True)
        raise
    return stage, recording, out


def _stage(cfg: Scenario, timer):
    from .scenario import build

    stage = build(cfg)
    stage.sim.timer = timer
    if stage.behaviour is not None:
        stage.behaviour.timer = timer
    return stage


def _start_resumed(config, out: Path, overrides, seed, flush_seconds: float, timer):
    """Set-up of ``--resume``: lock the original, rebuild its stage from the newest intact checkpoint,
    write the kept frames and a checkpoint to ``RUN.h5.resume``, then put that in the original's place."""
    from .recording import Recording

    given = _scenario(config, overrides, seed)[0] if config is not None else None
    lock_old = WriterLock.existing(out)  # refuses a live file and a read-only one before any work
    tmp = out.with_name(out.name + ".resume")
    recording = None
    try:
        try:
            tmp.unlink(missing_ok=True)  # a killed resume's leftover: we hold the original, so no one writes it
            lock_new = WriterLock.create(tmp, overwrite=False)
        except (OSError, SchoolError) as exc:
            msg = os_message(tmp, exc, "cannot remove") if isinstance(exc, OSError) else str(exc)
            raise WriteError(f"{out}: the resume cannot write its copy beside the file: {msg}") from None
        try:
            old, state, frames0, _, events0 = _open_resume(out, given)
            try:
                cfg = old.config
                stage = _stage(cfg, timer)
                if (why := ckpt.mismatch(state, cfg, stage.state_dict())) is not None:
                    raise SchoolError(f"{out}: the checkpoint does not match the run's config: {why} (allowed: "
                                      "a run file as `school run` wrote it)")
                try:
                    stage.load_state(state)
                except (KeyError, ValueError) as exc:
                    raise SchoolError(f"{out}: the checkpoint does not match the config ({exc})") from None
                recording = Recording(stage, tmp, flush_seconds=flush_seconds, lock=lock_new)
                recording.recorder.copy_frames(old.f, frames0, events0)
            finally:
                old.close()
            recording.start()
            recording.checkpoint()
            try:
                os.replace(tmp, out)
            except OSError as exc:
                raise SchoolError(os_message(out, exc, "cannot replace the run file with its resumed copy")) \
                    from None
        except BaseException as exc:
            if recording is not None:
                recording.recorder.abandon()
            lock_new.release()
            tmp.unlink(missing_ok=True)
            if isinstance(exc, WriteError):
                raise WriteError(f"{out}: the resume failed and left the file as it was: {exc}") from None
            raise
    finally:
        lock_old.release()  # after the replace its file is gone; before it, the original is untouched
    lock_new.path, lock_new.created = out, False
    recording.recorder.path = out
    return stage, recording, out


def _scenario(config, overrides, seed) -> tuple[Scenario, str]:
    """The validated scenario of a fresh run and the stem of its default output name."""
    if isinstance(config, Scenario):
        if seed is None:
            return config, "run"
        data = config.model_dump(mode="json", exclude_none=True)
        data["simulation"]["seed"] = seed
        return parse_config(data), "run"
    if config is None:
        raise SchoolError("run: give a config file (allowed: school run CONFIG)")
    return load_config(config, overrides, seed), Path(config).stem


class _Until:
    """Loop policy: when the run stops, and why (duration, --stop-at, --max-wall, a signal)."""

    def __init__(self, stage, stop_at: float | None, max_wall: float | None):
        dt = stage.config.simulation.dt
        self.total = stage.total_steps
        self.stop_step = self.total if stop_at is None else min(self.total, int(math.floor(stop_at / dt + 1e-9)))
        self.max_wall = max_wall
        self.wall0 = _time.monotonic()
        self.signal = _Stop()

    def reason(self, sim) -> str | None:
        """Why to stop before the next step, or None to go on."""
        if sim.step_index >= self.total:
            return "completed"
        if self.signal.signal is not None:
            return f"interrupted by {signal.Signals(self.signal.signal).name}"
        if self.max_wall is not None and _time.monotonic() - self.wall0 > self.max_wall:
            return f"stopped after {self.max_wall:g} s of wall time"
        if sim.step_index >= self.stop_step:
            return f"stopped at t = {sim.time:g} s"
        return None


def _loop(stage, recording, until: _Until, bar: _Progress) -> tuple[str, bool]:
    """Step and record until the policy says stop. Returns (reason, whether the state is mid-step)."""
    sim = stage.sim
    steps0 = sim.step_index
    try:
        with _signals(until.signal), sim.timer("other"):  # what the marked phases inside leave: the loop itself
            while (reason := until.reason(sim)) is None:
                recording.after_step(stage.step())
                bar.update(sim.time, sim.step_index - steps0)
    except NonFiniteStateError as exc:
        bar.close()
        recording.close(f"stopped: {exc}")
        raise
    except KeyboardInterrupt:  # a second Ctrl-C, mid-step: keep the last good checkpoint
        return "interrupted twice (resumes from the last checkpoint)", True
    except BaseException:
        bar.close()
        recording.close("crashed")
        raise
    return reason, False


def _finish(stage, recording, reason: str, half_step: bool, wall0: float, steps0: int) -> RunSummary:
    """Checkpoint an unfinished run, close the file clean and summarise what it holds."""
    from .io.reader import open_run

    sim = stage.sim
    if reason != "completed" and not half_step:
        recording.checkpoint()
    capped = {g.name: int(g.capped.sum()) for g in stage.groups if hasattr(g, "capped")}
    recording.recorder.close(reason, capped=capped)  # Recording.close, with the guard's counts
    recording.recorder.lock.release()
    wall = _time.monotonic() - wall0
    out = recording.path
    with open_run(out, check=False) as r:  # just written and closed by us
        counts = r.event_counts()
        frames = r.n_frames
    n_fish = sum(int(g.n) for g in stage.groups)
    return RunSummary(path=out, frames=frames, steps=sim.step_index, sim_time=sim.time, wall_time=wall,
                      fish_steps_per_s=(sim.step_index - steps0) * n_fish / max(wall, 1e-9), events=counts,
                      stop_reason=reason, completed=reason == "completed",
                      interrupted=reason.startswith("interrupted"), capped=capped)


def run(config: Scenario | str | Path | None, out: str | Path | None = None, resume: bool = False,
        progress: bool = True, *, overrides: list[str] | tuple[str, ...] = (), seed: int | None = None,
        flush_seconds: float = 0.5, max_wall: float | None = None, stop_at: float | None = None,
        timer=None, overwrite: bool = False) -> RunSummary:
    """Simulate a scenario and write its run file.

    Parameters
    ----------
    config : Scenario, str, Path or None
        A validated scenario or a TOML path (then ``overrides`` and ``seed`` apply).
        With ``resume`` it is optional, and must equal the run file's config.
    out : str or Path, optional
        Run file; default ``runs/<config stem>.h5``. With ``resume``, the file to continue.
    resume : bool
        Continue ``out`` from its newest intact checkpoint (a truncated file from the last
        checkpoint inside it; the frames after it are recomputed).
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
    overwrite : bool
        Replace an existing ``out`` (never the config itself, nor a file another writer holds).

    Returns
    -------
    RunSummary

    Raises
    ------
    SchoolError
        Bad config or file; an existing output without ``overwrite``; a live one.
        ``NonFiniteStateError`` (a SchoolError) after closing the file when a
        fish's state becomes non-finite; ``WriteError`` when the OS refuses a
        write (the file keeps every flushed frame).
    """
    if not 0 < flush_seconds <= 1.0:
        raise SchoolError(f"--flush: {flush_seconds:g} s (allowed: 0 < flush <= 1 s, so a killed run loses at most "
                          "one second of frames)")
    if stop_at is not None and not stop_at >= 0:
        raise SchoolError(f"--stop-at: {stop_at} is not a time (allowed: >= 0 s)")
    stage, recording, out = _start(config, out, resume, overrides, seed, flush_seconds,
                                   NULL_TIMER if timer is None else timer, overwrite)
    try:
        sim = stage.sim
        until = _Until(stage, stop_at, max_wall)
        steps0 = sim.step_index
        bar = _Progress(progress, stage.total_steps * sim.dt, sim.time, sum(int(g.n) for g in stage.groups))
        reason, half_step = _loop(stage, recording, until, bar)
        bar.update(sim.time, sim.step_index - steps0, force=True)
        bar.close()
        return _finish(stage, recording, reason, half_step, until.wall0, steps0)
    finally:
        recording.recorder.lock.release()


__all__ = ["run", "RunSummary"]
