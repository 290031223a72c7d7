"""The built-in AUV in Python (auvsim_fed.auv): the same trace hash,
episodes.csv and tracks.csv as the Rust AUV on the scenarios it accepts
(tests/federation.rs). Run one AUV, or several, each in its own process:

    ./run.sh run --federate auv:1=".venv/bin/python examples/python/auv.py" \
                 --federate auv:2=".venv/bin/python examples/python/auv.py"
"""

from auvsim_fed.auv import Auv, factory
from auvsim_fed.host import main

if __name__ == "__main__":
    main(factory(Auv))
