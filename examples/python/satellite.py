"""The built-in satellite gate in Python (auvsim_fed.satellite): the same
episodes.csv and trace hash as the Rust gate on a scenario without
satellite faults (tests/federation.rs).

    ./run.sh run configs/satellite-only.toml --federate satellite=".venv/bin/python examples/python/satellite.py"
"""

from auvsim_fed.host import main
from auvsim_fed.satellite import SatelliteGate

if __name__ == "__main__":
    main(lambda role, cell: SatelliteGate(cell.scenario))
