"""`school demo`: swim one fish and print its speed and Strouhal number."""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("demo", help="swim one fish at a tail-beat frequency and print speed and Strouhal number")
    p.add_argument("--frequency", type=float, nargs="+", default=[5.0], help="tail-beat frequencies, Hz (one fish each)")
    p.add_argument("--length", type=float, default=0.3, help="body length, m")
    p.add_argument("--propulsion", default="carangiform",
                   choices=("anguilliform", "subcarangiform", "carangiform", "thunniform"))
    p.add_argument("--dt", type=float, default=0.002, help="physics step, s")
    p.add_argument("--duration", type=float, default=6.0, help="simulated seconds")
    return p


def run(args) -> int:
    from ..measure import steady_swim

    r = steady_swim(frequency=args.frequency, length=args.length, propulsion=args.propulsion,
                    duration=args.duration, dt=args.dt)
    print(f"{args.propulsion}, L = {args.length} m, from rest for {args.duration} s")
    for k, f in enumerate(r.frequency):
        print(f"f = {f:5.2f} Hz: speed {r.speed[k]:.3f} m/s = {r.speed[k] / args.length:.2f} BL/s, "
              f"Strouhal {r.strouhal[k]:.3f}, slip {r.slip[k]:.2f}, head recoil {r.head_excursion[k] / args.length:.4f} L")
    return 0
