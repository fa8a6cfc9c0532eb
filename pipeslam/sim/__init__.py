"""Simulated pipe missions with exact ground truth (``pipeslam simulate``).

```python
from pipeslam.sim import load_scenario, simulate_mission, write_simulation
scenario = load_scenario("sewer", ["length_m=10"])
sim = simulate_mission(scenario, seed=1)     # .messages(), .truth, .truth_trajectory, .mission_config
write_simulation(scenario, "out/", seed=1, fmt="ros1")
```
"""

from pipeslam.sim.mission import SimulatedMission, simulate_mission
from pipeslam.sim.output import FORMATS, write_simulation
from pipeslam.sim.scenario import Scenario, load_scenario, scenario_names

__all__ = [
    "FORMATS",
    "Scenario",
    "SimulatedMission",
    "load_scenario",
    "scenario_names",
    "simulate_mission",
    "write_simulation",
]
