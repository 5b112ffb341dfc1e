"""`school tracks import`: a multi-animal tracker's output → a run file of tracked data."""

from __future__ import annotations


def add_parser(sub):
    from ..tracks import FORMATS

    p = sub.add_parser("tracks", help="bring real tracking data in (idtracker.ai, TRex, DeepLabCut, SLEAP, ...)",
                       description="Tracking data as run files that info, plot, render, export, compare and fit read.")
    tsub = p.add_subparsers(dest="tracks_command", required=True, metavar="ACTION")
    i = tsub.add_parser("import", help="import a tracking file as TRACKS.h5",
                        description="Read FILE (idtracker.ai trajectories.npy / without_gaps.npy, a TRex .npz per "
                                    "animal or their folder, or through the movement package DeepLabCut, SLEAP, "
                                    "LightningPose, Anipose or NWB files) and write a run file in body lengths and "
                                    "seconds, marked as tracked data. Gaps stay gaps: an animal not tracked in a "
                                    "frame is not alive there. See docs/analysis.md.")
    i.add_argument("file", metavar="FILE", help="the tracker's output file (TRex: one of its .npz or their folder)")
    i.add_argument("-o", "--output", required=True, metavar="TRACKS.h5", help="run file to write")
    i.add_argument("--format", choices=FORMATS, default=None, help="the file's format (default: from its name)")
    i.add_argument("--body-length", type=float, default=None, metavar="L",
                   help="one body length in the file's unit (px, cm, ...); default the file's own, or the keypoints'")
    i.add_argument("--fps", type=float, default=None, metavar="F", help="frames per second (default the file's)")
    i.add_argument("--head", default=None, metavar="KEYPOINT", help="pose files: the head keypoint (default the first)")
    i.add_argument("--tail", default=None, metavar="KEYPOINT", help="pose files: the tail keypoint (default the last)")
    i.add_argument("--species", default="fish", metavar="NAME", help="species name in the run file (default fish)")
    return p


def run(args) -> int:
    from ..tracks import import_tracks

    res = import_tracks(args.file, args.output, fmt=args.format, body_length=args.body_length, fps=args.fps,
                        head=args.head, tail=args.tail, species=args.species)
    print(res.text())
    return 0
