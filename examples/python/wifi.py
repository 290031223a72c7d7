"""The built-in wifi gate in Python (auvsim_fed.wifi): the same episodes.csv
and trace hash as the Rust gate on a scenario without wifi faults
(tests/federation.rs).

    ./run.sh run --federate wifi=".venv/bin/python examples/python/wifi.py"
"""

from auvsim_fed.host import main
from auvsim_fed.wifi import WifiGate

if __name__ == "__main__":
    main(lambda role, cell: WifiGate(cell.scenario))
