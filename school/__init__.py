"""school: fish schools with real swimming bodies (Gates 2001).

The Python API in one place::

    from school import Body, Simulation
    sim = Simulation(dt=0.002)
    fish = sim.add_group("mackerel", Body(length=0.3), count=1)
    fish.commands.frequency[:] = 5.0
    sim.step()
"""

__version__ = "0.1.0"

from .commands import RAPID_START, STEADY, TURN, Commands  # noqa: E402
from .errors import SchoolError, UnstableSettingError  # noqa: E402
from .simulation import Simulation  # noqa: E402
from .species import Body  # noqa: E402

__all__ = ["Body", "Simulation", "Commands", "STEADY", "TURN", "RAPID_START", "SchoolError",
           "UnstableSettingError", "__version__"]
