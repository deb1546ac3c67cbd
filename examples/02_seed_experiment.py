"""The seed's experiment from Python: run it, read its metrics, draw its figures.

Run: python examples/02_seed_experiment.py [OUT_DIR]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import elbowroom as er
from elbowroom.report.figures import write_run_figures
from elbowroom.scenario import load_scenario
from elbowroom.scenario.run import run_scenario


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="seed-"))
    # The first 3 s: the ball comes within d_safe and the elbow starts to turn away.
    scenario = load_scenario("seed", ["sim.duration=3.0"])
    result = run_scenario(scenario, out, plant="ideal", progress=False)
    for name, run in result.runs.items():
        m = run.metrics
        print(
            f"variant {name}: min distance {1e3 * m['min_distance_m']:.1f} mm, "
            f"hand error {1e6 * m['ee_error_dynamic_max_m']:.2f} um, "
            f"arm angle {m['arm_angle_change_deg']:+.1f} deg, "
            f"collisions {m['collisions']}"
        )
    log = result.runs["A"].log
    print(
        "logged",
        log.q.shape[0],
        "steps of",
        log.q.shape[1],
        "joints; forces up to",
        f"{log.f_v.max():.1f} N",
    )
    paths = write_run_figures(
        {k: r.log for k, r in result.runs.items()},
        out,
        title="seed",
        d_safe=scenario.avoidance.d_safe,
        d_lim=scenario.avoidance.d_lim,
    )
    print("figures:", ", ".join(p.name for p in paths[-2:]), "in", out)
    assert isinstance(result.runs["A"].setup.robot, er.Robot)


if __name__ == "__main__":
    main()
