"""Prints per-task success and the mean from a `lerobot-eval` output (`eval_info.json`).

    python examples/success_table.py eval_info.json ["task a,task b"]

With the comma list of `--env.task`'s tasks (an env whose group holds several tasks: aloha_cameras, franka_kitchen)
the rows are those tasks, from eval_info's `per_task`; without it, eval_info's groups.
"""

import json
import sys


def main(path: str, tasks: str | None = None) -> None:
    info = json.load(open(path))
    names = [t.strip() for t in tasks.split(",") if t.strip()] if tasks else []
    if names and len(names) == len(info["per_task"]):
        rows = {
            names[entry["task_id"]]: {
                "n_episodes": len(entry["metrics"]["successes"]),
                "pc_success": 100.0 * sum(entry["metrics"]["successes"]) / len(entry["metrics"]["successes"]),
            }
            for entry in info["per_task"]
        }
    else:
        rows = info["per_group"]
    width = max(len(t) for t in [*rows, "mean over tasks"])
    print(f"\n{'task'.ljust(width)}  episodes  success")
    for task, metrics in rows.items():
        print(f"{task.ljust(width)}  {metrics['n_episodes']:>8}  {metrics['pc_success']:>6.1f}%")
    mean = sum(m["pc_success"] for m in rows.values()) / len(rows)
    print(f"{'mean over tasks'.ljust(width)}  {info['overall']['n_episodes']:>8}  {mean:>6.1f}%")


if __name__ == "__main__":
    main(*sys.argv[1:3])
