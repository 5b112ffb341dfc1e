"""`school demo`: swim one fish and print its speed and Strouhal number."""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("demo", help="swim one fish at a tail-beat frequency and print speed and Strouhal number")
    p.add_argument("--frequency", type=float, default=5.0, help="tail-beat frequency, Hz")
    p.add_argument("--length", type=float, default=0.3, help="body length, m")
    p.add_argument("--propulsion", default="carangiform")
    p.add_argument("--duration", type=float, default=6.0, help="simulated seconds")
    return p


def run(args) -> int:
    from ..measure import steady_swim

    r = steady_swim(frequency=args.frequency, length=args.length, propulsion=args.propulsion, duration=args.duration)
    print(f"{args.propulsion}, L = {args.length} m, f = {args.frequency} Hz")
    print(f"speed {r.speed:.3f} m/s = {r.speed / args.length:.2f} BL/s, Strouhal {r.strouhal:.3f}, slip {r.slip:.2f}")
    return 0
