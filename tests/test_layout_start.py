"""The first frame has no overlap (issue 14, "no overlap in any frame"; issue 17, the lattice start).

school.layout keeps parallel fish the body's extent apart (its length and the rounded capsule
ends the contact model sees, and the width a tail beat sweeps), so a random box or sphere filled
to its capacity starts with no two surfaces intersecting, as school.measure.overlap measures them.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import REPO

from school.config import load_config, parse_config
from school.layout import abreast_width, body_extent, layout_capacity, min_separation
from school.measure import overlap
from school.scenario import build


@pytest.mark.parametrize("name", ["school.toml", "predator_prey.toml"])
def test_first_frame_of_the_shipped_scenes_has_no_overlap(name):
    """The default scene and the headline scene (every species, the shark too) start with no overlap."""
    scene = build(load_config(REPO / "configs" / name))
    o = overlap(scene.groups)
    assert o.count == 0 and o.depth == 0.0, (name, o)


AXIS, OBLIQUE = [1, 0, 0], [1, 1, 0.3]


def _packed(layout: str, seed: int, heading=AXIS) -> dict:
    """300 mackerel-profile fish (length jitter 10 %, 20 segments) in a box or sphere holding few more."""
    ini = {"layout": layout, "center": [0, 0, 0], "heading": heading, "speed": 0.6}
    ini.update(size=[2.6, 2.6, 2.6]) if layout == "box" else ini.update(radius=1.75)
    return {"simulation": {"duration": 1.0, "dt": 0.002, "seed": seed},
            "species": [{"name": "mackerel", "body": "swimmer", "count": 300, "length": 0.3, "length_jitter": 0.1,
                         "segments": 20, "propulsion": "carangiform", "initial": ini}]}


@pytest.mark.parametrize("heading", [AXIS, OBLIQUE], ids=["axis", "oblique"])
@pytest.mark.parametrize("layout", ["box", "sphere"])
def test_a_packed_random_layout_starts_without_overlap(layout, heading):
    """Filled to over half of its cells, in six seeds: no two bodies overlap in the first frame. With cells of
    one body length (the spacing before), the sphere of seed 0 started two fish end to end, their rounded
    head and tail 5 mm inside each other. A heading along a world axis needs cells of the larger of the
    extent and the abreast width; an oblique one (in line with no cell axis) their hypotenuse."""
    sp = parse_config(_packed(layout, 0, heading)).species[0]
    cap, need, _ = layout_capacity(sp)
    lmax = sp.length * (1 + sp.length_jitter)
    along, across = body_extent(sp) * lmax, abreast_width(sp)
    assert need == pytest.approx(max(along, across) if heading == AXIS else np.hypot(along, across))
    assert need > 1.04 * lmax
    assert 300 <= cap < 600, cap  # over half the cells filled
    for seed in range(6):
        o = overlap(build(parse_config(_packed(layout, seed, heading))).groups)
        assert o.count == 0, (layout, heading, seed, o)


def test_body_extent_counts_the_rounded_ends():
    """A body's extent is one length plus the end caps of its first and last capsules (their midpoint
    half-widths): a profile of constant half-width w gives 1 + 2w; random headings keep twice the reach."""
    sp = parse_config(_packed("box", 0)).species[0]
    flat = sp.model_copy(update={"profile": sp.profile.model_copy(update={"half_width": [0.05] * len(sp.profile.s)})})
    assert body_extent(flat) == pytest.approx(1.1)
    assert 1.0 < body_extent(sp) < 1.1
    rnd = sp.model_copy(update={"initial": sp.initial.model_copy(update={"heading": "random"})})
    assert min_separation(rnd) > min_separation(sp)
