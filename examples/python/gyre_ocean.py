"""An ocean the built-in one cannot be: a current that varies in space and time.

The time-periodic double gyre of Shadden, Lekien & Marsden (2005), a
standard test flow for drifting bodies, scaled to the mission area. While
an AUV dives from `dive_from` to its target, the current carries it: the
AUV steers along its planned straight line in the water, and the water
moves under it, so its drift is the integral of the current along its
path over the dive, integrated here with fourth-order Runge-Kutta.

    ./run.sh run configs/calm.toml --federate ocean=".venv/bin/python examples/python/gyre_ocean.py --amplitude 2e-5"

Its current replaces the scenario's, so it runs only on a scenario without
one (configs/calm.toml): on one with a [current] the run is refused rather
than the scenario's current silently dropped (auvsim_fed/honours.py).

Flags (before the co-sim's own arguments, which the launcher appends):
  --amplitude A   peak current speed scale, km/s (default 2e-5, ~0.07 km/h)
  --width L       gyre half-width, km (default 5)
  --period T      period of the gyres' oscillation, s (default 20000)
  --epsilon E     how far the gyres' dividing line swings (default 0.25)
  --steps N       Runge-Kutta steps per dive (default 32)
"""

import argparse
import math
import sys

from auvsim_fed.host import main
from auvsim_fed.ocean import Ocean


class DoubleGyre:
    def __init__(self, amplitude, width, period, epsilon):
        self.a, self.l, self.omega, self.eps = amplitude, width, 2 * math.pi / period, epsilon

    def velocity(self, x, y, t):
        """km/s at (x, y) km, t s: the double gyre on [0, 2L] x [0, L]."""
        s = self.eps * math.sin(self.omega * t)
        X = x / self.l
        f = s * X * X + (1 - 2 * s) * X
        dfdx = (2 * s * X + 1 - 2 * s) / self.l
        u = -math.pi * self.a * math.sin(math.pi * f) * math.cos(math.pi * y / self.l)
        v = math.pi * self.a * math.cos(math.pi * f) * math.sin(math.pi * y / self.l) * dfdx * self.l
        return u, v

    def drift(self, start, target, t0, duration, steps):
        """The current's displacement of a body steering from start to target over duration s."""
        if duration <= 0:
            return 0.0, 0.0
        h = duration / steps
        dx = dy = 0.0

        def rate(t, dx, dy):
            k = (t - t0) / duration
            px = start[0] + (target[0] - start[0]) * k + dx
            py = start[1] + (target[1] - start[1]) * k + dy
            return self.velocity(px, py, t)

        for i in range(steps):
            t = t0 + i * h
            k1 = rate(t, dx, dy)
            k2 = rate(t + h / 2, dx + h / 2 * k1[0], dy + h / 2 * k1[1])
            k3 = rate(t + h / 2, dx + h / 2 * k2[0], dy + h / 2 * k2[1])
            k4 = rate(t + h, dx + h * k3[0], dy + h * k3[1])
            dx += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            dy += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        return dx, dy


class GyreOcean(Ocean):
    def __init__(self, gyre, steps):
        super().__init__()
        self.gyre, self.steps = gyre, steps

    def displace(self, m):
        t0 = (m.sent_us - m.dive_us) / 1e6
        start, target = (m.dive_from.x, m.dive_from.y), (m.pos.x, m.pos.y)
        dx, dy = self.gyre.drift(start, target, t0, m.dive_us / 1e6, self.steps)
        return dx, dy, f" (double gyre over a {m.dive_us / 1e6:.1f} s dive)"


def positive(name):
    def parse(text):
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: `{text}` is not a number")
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"{name}: must be a positive finite number, got {text}")
        return v
    return parse


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="a double-gyre ocean federate")
    parser.add_argument("--amplitude", type=positive("--amplitude"), default=2e-5)
    parser.add_argument("--width", type=positive("--width"), default=5.0)
    parser.add_argument("--period", type=positive("--period"), default=20000.0)
    parser.add_argument("--epsilon", type=float, default=0.25)
    parser.add_argument("--steps", type=int, default=32)
    args = parser.parse_known_args()[0]
    if args.steps < 1 or args.steps > 100000:
        print("error: ocean process: --steps: 1 to 100000", file=sys.stderr)
        sys.exit(2)
    gyre = DoubleGyre(args.amplitude, args.width, args.period, args.epsilon)
    main(lambda role, cell: GyreOcean(gyre, args.steps), parser)
