"""The plant demo as a script: scripted winch profile → winches → cable plant
→ tension sensors, no controller. Same as `cdpr-drake plant-demo`.

    python diagrams/plant_demo.py --out runs/plant-demo
"""

import argparse

from cdpr_drake.assembly.plant_demo import PlantDemoConfig
from cdpr_drake.simulation.plant_demo import run

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="runs/plant-demo")
    parser.add_argument("--duration", type=float, default=8.0)
    args = parser.parse_args()
    run_dir = run(PlantDemoConfig(duration_s=args.duration), args.out)
    print(f"{run_dir.meta['status']}: {run_dir.path}")
