"""Appends one JSON line for a finished embodiment_job.sh run (train + eval of one policy) to a results file.

    python examples/embodiment_result.py --embodiment aloha --policy act --tasks transfer_cube \
        --run outputs/aloha/transfer_cube/act --demos_log outputs/aloha/data_transfer_cube.demos.log \
        --out examples/results/embodiments.jsonl

Reads per-task success and each episode's highest reward from the run's `eval/eval_info.json` (ALOHA's reward
counts the stages reached, 0-4, so it shows how far a failing policy gets), the expert's success per task from the demo
generator's log ("expert success <task>: N%"), wall times from the `train.log` / `eval.log` lines `/usr/bin/time`
wrote, steps and batch size from the checkpoint's `train_config.json`, and records `--command` (the job command
line that produced the run) as given. Rewrites an existing line for the same (embodiment, tasks, policy).
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

from provenance import repo_commit, utc_stamp


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    for name in ("embodiment", "policy", "tasks"):
        parser.add_argument(f"--{name}", required=True)
    parser.add_argument("--run", type=Path, required=True)
    parser.add_argument("--demos_log", type=Path, required=True)
    parser.add_argument("--out", type=Path, default=Path("examples/results/embodiments.jsonl"))
    parser.add_argument("--command", default="", help="the job command line that produced the run")
    args = parser.parse_args()
    tasks = [t.strip() for t in args.tasks.split(",") if t.strip()]
    info = json.loads((args.run / "eval" / "eval_info.json").read_text())
    per_task = {
        tasks[e["task_id"]]: 100.0 * sum(e["metrics"]["successes"]) / len(e["metrics"]["successes"])
        for e in info["per_task"]
    }
    max_rewards = {tasks[e["task_id"]]: e["metrics"]["max_rewards"] for e in info["per_task"]}
    expert = {t: float(v) for t, v in re.findall(r"expert success (.+?): (\d+)%", args.demos_log.read_text())}
    walls = {}
    for phase in ("train", "eval"):
        found = re.findall(rf"{phase} wall ([0-9.]+) s", (args.run / f"{phase}.log").read_text())
        walls[f"{phase}_s"] = float(found[-1]) if found else None
    train_cfg = json.loads((args.run / "train/checkpoints/last/pretrained_model/train_config.json").read_text())
    row = {
        "embodiment": args.embodiment,
        "tasks": args.tasks,
        "policy": args.policy,
        "per_task_success": per_task,
        "mean_success": sum(per_task.values()) / len(per_task),
        "max_rewards": max_rewards,
        "episodes_per_task": len(info["per_task"][0]["metrics"]["successes"]),
        "expert_success": {t: expert.get(t) for t in tasks},
        "steps": train_cfg["steps"],
        "batch_size": train_cfg["batch_size"],
        **walls,
        "commit": repo_commit(),
        "date": utc_stamp(),
        "command": args.command,
    }
    rows = []
    if args.out.exists():
        rows = [json.loads(line) for line in args.out.read_text().splitlines() if line.strip()]
    key = (row["embodiment"], row["tasks"], row["policy"])
    rows = [r for r in rows if (r["embodiment"], r["tasks"], r["policy"]) != key] + [row]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("".join(json.dumps(r) + "\n" for r in rows))
    print(f"{key}: mean success {row['mean_success']:.1f} % -> {args.out}")


if __name__ == "__main__":
    main()
