"""The built-in central planner in Python (auvsim_fed.planner): the same
episodes.csv and trace hash as the Rust planner on a scenario without
process faults (tests/federation.rs).

    ./run.sh run --federate planner=".venv/bin/python examples/python/planner.py"
"""

from auvsim_fed.host import main
from auvsim_fed.planner import Planner

if __name__ == "__main__":
    main(lambda role, cell: Planner(cell.scenario))
