"""The tutorial's federate (docs/TUTORIAL.md): the built-in wifi gate, except
that east of x = 5 km the water is murky and the radio reaches only half as
far. Everything else (when listens expire, how groups link) is the
built-in gate's, inherited.

    ./run.sh run --federate wifi=".venv/bin/python examples/python/murky_wifi.py"
"""

from auvsim_fed.host import main
from auvsim_fed.wifi import WifiGate

MURKY_FROM_X_KM = 5.0


class MurkyWifi(WifiGate):
    def in_range(self, a, b) -> bool:
        murky = a[0] > MURKY_FROM_X_KM or b[0] > MURKY_FROM_X_KM
        reach = self.range_km / 2 if murky else self.range_km
        dx, dy = a[0] - b[0], a[1] - b[1]
        return (dx * dx + dy * dy) ** 0.5 < reach


if __name__ == "__main__":
    main(lambda role, cell: MurkyWifi(cell.scenario))
