#!/usr/bin/env python3
# Usage: python3 scripts/check_lerobot.py OUT   (needs `pip install datasets pandas`; not part of CI)
# Loads a cutbench LeRobot export the way LeRobot 0.4.4's LeRobotDataset does (lerobot/datasets/utils.py:
# load_nested_dataset, get_hf_features_from_features, load_tasks, load_episodes), without torch; then,
# when `lerobot` (0.4.4, with PyTorch) is installed, with LeRobotDataset itself, frame against frame.
import json, sys
from pathlib import Path
import datasets, pandas as pd
root = Path(sys.argv[1])
info = json.loads((root / "meta/info.json").read_text())
assert info["codebase_version"] == "v3.0"
feats = {}
for k, ft in info["features"].items():
    shape = tuple(ft["shape"])
    feats[k] = datasets.Value(ft["dtype"]) if shape == (1,) else datasets.Sequence(length=shape[0], feature=datasets.Value(ft["dtype"]))
features = datasets.Features(feats)
paths = sorted((root / "data").glob("*/*.parquet"))
hf = datasets.Dataset.from_parquet([str(p) for p in paths], features=features)
eps = datasets.Dataset.from_parquet([str(p) for p in sorted((root / "meta/episodes").glob("*/*.parquet"))])
tasks = pd.read_parquet(root / "meta/tasks.parquet")
stats = json.loads((root / "meta/stats.json").read_text())
assert len(hf) == info["total_frames"] and len(eps) == info["total_episodes"] and len(tasks) == info["total_tasks"]
ep = eps[5]
frames = hf.select(range(ep["dataset_from_index"], ep["dataset_to_index"]))
assert all(i == 5 for i in frames["episode_index"]) and len(frames) == ep["length"]
item = hf[ep["dataset_from_index"]]
print("frames", len(hf), "episodes", len(eps), "tasks", len(tasks))
print("episode 5:", ep["cut"], ep["tasks"], "task of its first frame:", tasks.iloc[item["task_index"]].name)
print("state", item["observation.state"][:3], "stats keys", sorted(stats)[:4])
assert tasks.iloc[item["task_index"]].name == ep["tasks"][0]
assert set(stats) == set(info["features"]), sorted(set(info["features"]) ^ set(stats))
try:
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
except ImportError as e:
    print(f"ok (LeRobotDataset not run: {e})")
    sys.exit(0)
ds = LeRobotDataset("local/cutbench", root=root)
assert len(ds) == len(hf) and ds.num_episodes == len(eps), (len(ds), ds.num_episodes)
for i in (0, ep["dataset_from_index"], len(hf) - 1):
    a, b = ds[i], hf[i]
    for k in ("observation.state", "observation.velocity", "observation.effort"):
        assert torch.equal(a[k], torch.tensor(b[k], dtype=torch.float32)), (i, k)
    assert int(a["episode_index"]) == b["episode_index"] and a["task"] == tasks.iloc[b["task_index"]].name
batch = next(iter(torch.utils.data.DataLoader(ds, batch_size=64, shuffle=True)))
print("LeRobotDataset", len(ds), "frames,", ds.num_episodes, "episodes; a batch of", tuple(batch["observation.state"].shape))
print("ok")
