"""The controls of each mode on the page, the same as its window's (docs/interactive.md).

Each function lays out its widgets under the view of a :class:`~school.web.page.Page` and wires them to
the session's plain methods; the keys of the window work on the page too (:meth:`Page.on_key`).

:func:`playback`
    Play / pause, speed, cameras, the time slider, and the run's observables with a marker at the
    current time.
:func:`modelling`
    One slider per species parameter, turn / rapid-start previews, pause, view, save.
:func:`driving`
    A click or drag on the view steers; speed, turns, rapid start, camera and zoom buttons.
"""

from __future__ import annotations

from ..viz.camera import CAMERA_MODES
from . import plot


def _buttons(page, items) -> None:
    """One row of buttons: ``(label, fn, id)``."""
    from trame.widgets import html

    with html.Div(classes="bar"):
        for label, fn, ident in items:
            html.Button(label, click=lambda fn=fn: page.act(fn), id=ident)


def playback(page) -> None:
    """Controls of ``school play`` for a :class:`~school.viz.Player` on ``page``."""
    from trame.widgets import html

    player, state = page.session, page.state

    def copy():
        state.frame = player.frame
        state.last_frame = player.n_frames - 1
        t = player.scene.view.times
        span = float(t[-1] - t[0]) if len(t) > 1 else 0.0
        share = (float(t[player.frame] - t[0]) / span) if span > 0 else 0.0
        state.marker_style = f"left: calc({100 * share:.3f}% - 1px);"
        if player.n_frames != seen["frames"]:   # a run still being written grew: redraw its observables
            seen["frames"] = player.n_frames
            state.plot = _plot(player)

    seen = {"frames": player.n_frames}
    state.plot = _plot(player)
    copy()
    page.after_tick(copy)

    @state.change("frame")
    def _scrub(frame, **_):
        if int(frame) != player.frame:
            page.act(player.on_slider, float(frame))

    _buttons(page, [("play / pause (space)", player.toggle_play, "play"), ("slower (−)", player.slower, "slower"),
                    ("faster (+)", player.faster, "faster"), ("◀ frame", lambda: player.step(-1), "back"),
                    ("frame ▶", lambda: player.step(1), "forward")])
    _buttons(page, [(f"{mode} ({k})", lambda m=mode: player.set_camera(m), f"camera-{mode}")
                    for k, mode in enumerate(CAMERA_MODES, start=1)])
    with html.Div(classes="bar"):
        html.Span("time")
        html.Input(type="range", min=0, max=("last_frame",), step=1, v_model_number=("frame",), id="time",
                   style=f"width: {page.session.scene.size[0] - 60}px;")
    with html.Div(classes="plot", id="plot", style=f"width: {page.session.scene.size[0]}px;", v_if="plot"):
        html.Img(src=("plot",))
        html.Div(classes="marker", style=("marker_style",), id="marker")
    html.Div("no observables in this run file", v_if="!plot", classes="status")


def _plot(player) -> str:
    rows = plot.observable_rows(player.scene.view.run)
    text = plot.svg(player.scene.view.times, rows, player.scene.size[0])
    return plot.data_uri(text) if text else ""


def modelling(page) -> None:
    """Controls of ``school model`` for a :class:`~school.interactive.Modeller` on ``page``."""
    from trame.widgets import html

    from ..interactive.model import SLIDERS

    m, state = page.session, page.state

    def copy():
        for s in SLIDERS:
            state[f"s_{s.name}"] = float(m.value(s.name))
            state[f"t_{s.name}"] = m.slider_text(s.name)

    copy()
    page.after_tick(copy)
    with html.Div(classes="sliders"):
        for s in SLIDERS:
            lo, hi = m.slider_range(s.name)
            step = 1 if s.name == "propulsion" else (hi - lo) / 200
            html.Span(f"{{{{ t_{s.name} }}}}", id=f"label-{s.name}")
            html.Input(type="range", min=lo, max=hi, step=step, value=(f"s_{s.name}",), id=f"slider-{s.name}",
                       change=(lambda v, n=s.name: page.act(m.on_slider, n, float(v)), "[$event.target.value]"))
    _buttons(page, [("turn (t)", m.preview_turn, "turn"), ("rapid start (r)", m.preview_rapid_start, "rapid"),
                    ("save (s)", m.save, "save"), ("pause (space)", m.toggle_pause, "pause"),
                    ("side / top view (v)", m.toggle_view, "view-toggle")])


def driving(page) -> None:
    """Controls of ``school drive`` for a :class:`~school.interactive.Driver` on ``page``."""
    d = page.session
    _buttons(page, [("faster (↑)", d.speed_up, "up"), ("slower (↓)", d.slow_down, "down"),
                    ("turn left (←)", d.turn_left, "left"), ("turn right (→)", d.turn_right, "right"),
                    ("rapid start (space)", d.rapid_start, "rapid"), ("camera (c)", d.next_camera, "camera"),
                    ("zoom in (+)", d.zoom_in, "zoom-in"), ("zoom out (−)", d.zoom_out, "zoom-out")])


__all__ = ["playback", "modelling", "driving"]
