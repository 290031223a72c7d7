"""An AUV with a replan policy of its own: SPIRAL-SEARCH, put into
Algorithm 1 before the scenario's policies (auvsim_fed.auv, policies.py).

When CANCONNECT fails, the partner is often close to the rendezvous point P
but just out of wifi range: the current pushed it off P as it pushed this
AUV, and often no farther from this AUV than R. SPIRAL-SEARCH listens c_w
where it surfaced first (a link there saves the way to P), then goes to P
and listens c_w, then flies an outward spiral around P (POINTS points, out
to RADIUS times the wifi range R) listening c_w at each, and finally
waits W at P. If that does not restore
the rationale, Algorithm 1 falls through to the scenario's next policy
(R-GOTO, then R-SATELLITE on the default scenario).

Its runs are counted in the R-CONNECT-GOTO slot of `policy_runs` (the
stats and tracks files know only the five built-in policies; the trace
says `running SPIRAL-SEARCH`).

    ./run.sh run --federate auv:1=".venv/bin/python examples/python/spiral_auv.py" \
                 --federate auv:2=".venv/bin/python examples/python/spiral_auv.py"
"""

import argparse
import math

from auvsim_fed.auv import Auv, factory
from auvsim_fed.host import main
from auvsim_fed.policies import Connect, Goto, Policy


class SpiralSearch(Policy):
    name = "SPIRAL-SEARCH"
    beta = frozenset({"CANCONNECT"})
    counts_as = "R-CONNECT-GOTO"

    def __init__(self, points: int = 6, radius: float = 1.5):
        self.points, self.radius = points, radius

    def spiral(self, center, r_km):
        """`points` points on an outward spiral around `center`, a quarter turn apart."""
        px, py = center
        out = []
        for k in range(1, self.points + 1):
            rho = self.radius * r_km * k / self.points
            a = k * math.pi / 2
            out.append((px + rho * math.cos(a), py + rho * math.sin(a)))
        return out

    def program(self, s):
        c = s.constants
        attempt = Connect(s.partner, c.cw_us)
        ops = [attempt, Goto(s.target), attempt]
        for p in self.spiral(s.target, c.wifi_range):
            ops += [Goto(p), attempt]
        return ops + [Goto(s.target), Connect(s.partner, c.w_us)]


def make_auv_class(points: int, radius: float):
    class SpiralAuv(Auv):
        custom_policies = (SpiralSearch(points, radius),)
    return SpiralAuv


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=6, help="points of the spiral (default 6)")
    parser.add_argument("--radius", type=float, default=1.5, help="outer radius in units of R (default 1.5)")
    known, _ = parser.parse_known_args()
    main(factory(make_auv_class(known.points, known.radius)), parser)
