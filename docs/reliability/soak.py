"""The soak of docs/reliability.md: many episodes in one process, memory and open files
sampled as they run; nothing may grow.

    python docs/reliability/soak.py [--episodes 1000] [--scenario case_ii] [--planner enhanced] [--every 50]

Runs the episodes one after another in this process (seeds 1, 2, ...; one planner built
once and reset by each episode, as ``navkit compare`` does), with traces recorded (the
default of ``run_episode``) so that their temporary files are exercised too. Every
``--every`` episodes it prints the episode count, the resident set size (VmRSS) and the
peak (VmHWM) [MiB] from /proc/self/status, the open file descriptors (/proc/self/fd) and
the temporary files navkit holds, then a summary: the growth of RSS from the first sample
after warm-up to the last, and the largest number of open files seen.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import navkit
from navkit.experiments import build_planner
from navkit.scenario import load_scenario
from navkit.simulation import run_episode


def status_mib(key: str) -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1]) / 1024
    return float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--scenario", default="case_ii")
    parser.add_argument("--planner", default="enhanced")
    parser.add_argument("--every", type=int, default=50)
    args = parser.parse_args()
    registry = navkit.load_plugins().registry
    scenario = load_scenario(args.scenario, registry)
    planner = build_planner(args.planner, scenario, registry)
    samples = []
    started = time.perf_counter()
    print("episodes  rss_mib  peak_mib  open_fds  ticks")
    ticks = 0
    for episode in range(1, args.episodes + 1):
        result = run_episode(scenario, planner, registry, seed=episode)
        ticks += result.metrics["ticks"]
        del result
        if episode % args.every == 0 or episode == 1:
            row = (episode, status_mib("VmRSS"), status_mib("VmHWM"), len(os.listdir("/proc/self/fd")), ticks)
            samples.append(row)
            print(f"{row[0]:8d}  {row[1]:7.1f}  {row[2]:8.1f}  {row[3]:8d}  {row[4]}", flush=True)
    elapsed = time.perf_counter() - started
    warm = samples[1] if len(samples) > 1 else samples[0]
    last = samples[-1]
    print(f"{args.episodes} episodes ({ticks} ticks) of {args.scenario} with {args.planner} in {elapsed:.0f} s; "
          f"RSS {warm[1]:.1f} MiB after {warm[0]} episodes, {last[1]:.1f} MiB after {last[0]} "
          f"({last[1] - warm[1]:+.1f} MiB); peak {last[2]:.1f} MiB; open files {min(s[3] for s in samples)}-{max(s[3] for s in samples)}")


if __name__ == "__main__":
    main()
