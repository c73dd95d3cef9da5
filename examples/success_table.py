"""Prints per-task success and the mean from a `lerobot-eval` output (`eval_info.json`)."""

import json
import sys


def main(path: str) -> None:
    info = json.load(open(path))
    groups = info["per_group"]
    width = max(len(t) for t in groups)
    print(f"\n{'task'.ljust(width)}  episodes  success")
    for task, metrics in groups.items():
        print(f"{task.ljust(width)}  {metrics['n_episodes']:>8}  {metrics['pc_success']:>6.1f}%")
    mean = sum(m["pc_success"] for m in groups.values()) / len(groups)
    print(f"{'mean over tasks'.ljust(width)}  {info['overall']['n_episodes']:>8}  {mean:>6.1f}%")


if __name__ == "__main__":
    main(sys.argv[1])
