"""Time FASTSim 3 (pip package `fastsim`) on the UDDS cycle, per simulated second.

Used by `benches/fastsim/ratio`, which interleaves these rounds with vera-rig's own race
so that both are measured in the same session (issue 28). Not part of `cargo test`.

Prints one line of JSON: the vehicle, the cycle's simulated seconds, and the min / median /
max wall time of `SimDrive.run()` over `--runs` fresh simulations, with the history kept
(FASTSim's default `save_interval` of 1) and without it (`save_interval` None).
"""

import argparse
import json
import statistics
import time

import fastsim as fsim


def time_walks(vehicle, cycle, runs):
    """Wall seconds of `run()` for `runs` fresh SimDrives (construction not timed)."""
    times = []
    for _ in range(runs):
        sim = fsim.SimDrive(vehicle, cycle)
        start = time.perf_counter()
        sim.run()
        times.append(time.perf_counter() - start)
    return times


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=30)
    parser.add_argument("--vehicle", default="2012_Ford_Fusion.yaml")
    args = parser.parse_args()
    cycle = fsim.Cycle.from_resource("udds.csv")
    simulated_s = cycle.to_dict()["time_seconds"][-1]
    with_history = fsim.Vehicle.from_resource(args.vehicle)
    totals_only = fsim.Vehicle.from_resource(args.vehicle)
    totals_only.set_save_interval(None)
    time_walks(with_history, cycle, 3)  # warm-up
    out = {"fastsim": fsim.__version__ if hasattr(fsim, "__version__") else "3",
           "vehicle": args.vehicle, "cycle": "udds", "simulated_s": simulated_s}
    for name, vehicle in (("history", with_history), ("totals", totals_only)):
        times = time_walks(vehicle, cycle, args.runs)
        out[name] = {"min_s": min(times), "median_s": statistics.median(times),
                     "max_s": max(times)}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
