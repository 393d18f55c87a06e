"""Do pose-diverse demonstrations train a policy, and how does success grow with their number?

Question (issue 20 D): from an exported dataset (best one made with ``replay --poses N``), train
ACT with lerobot's own ``lerobot-train`` on CPU on the first n train episodes (a seeded
subset, for each n of ``--demos``), for a bounded number of steps, then roll each policy out
closed-loop with ``python -m pipeline policy-eval`` on held-out object poses: success rate (95 %
Wilson) against n.

``--fixed-pose`` adds the baseline the issue asks for: a policy trained only on the train
episodes at the object's resting pose (what an export without ``--poses`` ships), trained and
evaluated the same way, as row ``fixed``.

The dataset: DATASET_DIR, or built by ``--from-run RUN --evaluations 203,1012,1332 --poses 100``
with the pipeline's own commands into ``OUT/data``: those successes of RUN's search (its
evaluation numbers; e.g. the grasps ``benchmarks/pose_transfer.py --from-run RUN`` finds
transferring best) open a search of exactly that many evaluations (``--init-from``, so they are
its only successes), replay re-targets each to ``--poses`` object poses in the default region
and export writes what grasps. A few similar grasps at many poses is one grasping strategy a
small policy can learn; the archive's many different grasps at one pose each would ask it to
average strategies.

Several objects (issue 29, item 3): ``--from-run`` once per object, as ``RUN:203,1012,1332``
or just ``RUN`` (its ``--grasps-per-object`` most robust validated grasps, in distinct cells, or
with ``--one-cell`` all from its most robust cell; with ``--select transfer`` the ones of its
``--screen-grasps`` most robust that grasp at the most of ``--screen-poses`` poses):
each object's grasps are re-targeted to ``--poses`` poses into ``OUT/data/<object>``, merged
into one dataset (``python -m pipeline merge``, ``OUT/data/merged``), one policy trains on the
merged train split, and it is evaluated on every object apart: a row per (subset, object).

Resumable: each n trains into ``OUT/n<n>/train`` with checkpoints every ``--save-freq`` steps;
a rerun resumes lerobot-train from ``checkpoints/last`` (``--resume=true``) and skips what is
finished (a training that reached ``--steps``, an evaluation whose report exists).

Usage: python -m benchmarks.policy_from_data (DATASET_DIR | --from-run RUN --evaluations 1,2)
           [--poses 100] --demos 12,48,229 --steps 12000 --episodes 50 [--fixed-pose] [--out DIR]
           [--policy-args "--policy.chunk_size=24 ..."]
       python -m benchmarks.policy_from_data --from-run RUN_A[:E1,E2] --from-run RUN_B ...
           [--grasps-per-object 3] [--poses 50] --demos all --episodes 30 --out DIR
Output: OUT/results.json and a table (n, object, episodes, success rate, interval).
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks.policy_grasps import most_robust, most_transferable
from pipeline.objects.catalogue import file_sha256
from pipeline.util.atomic import write_json

#: A 1.5 M-parameter ACT on the state features only: one action chunk of 1 s (24 control steps),
#: half of it played before the next observation, no VAE (one grasping strategy to learn), and
#: 10× ACT's default learning rate, which is tuned for its 40 M-parameter image model.
SMALL_ACT = ("--policy.dim_model=128 --policy.n_heads=4 --policy.dim_feedforward=512 "
             "--policy.n_encoder_layers=2 --policy.n_decoder_layers=1 --policy.chunk_size=24 "
             "--policy.n_action_steps=12 --policy.use_vae=false --policy.optimizer_lr=1e-4")


def _last_step(train: Path) -> int:
    """The step of ``train``'s last checkpoint (0: none)."""
    state = train / "checkpoints" / "last" / "training_state" / "training_step.json"
    return int(json.loads(state.read_text())["step"]) if state.is_file() else 0


def train(dataset: Path, info: dict, episodes: list[int], out: Path, args) -> float:
    """lerobot-train on ``episodes`` until ``args.steps``; returns the seconds spent now."""
    folder = out / "train"
    done = _last_step(folder)
    if done >= args.steps:
        return 0.0
    common = [f"--steps={args.steps}", f"--save_freq={args.save_freq}", "--eval_freq=0",
              f"--log_freq={args.log_freq}", "--wandb.enable=false", f"--seed={args.seed}"]
    if done:  # lerobot's own resume: model, optimiser, scheduler and step from the checkpoint
        config = folder / "checkpoints" / "last" / "pretrained_model" / "train_config.json"
        command = ["--resume=true", f"--config_path={config}", *common]
    else:
        shutil.rmtree(folder, ignore_errors=True)  # killed before its first checkpoint
        command = [f"--dataset.repo_id={info['lerobot_repo_id']}",
                   f"--dataset.root={dataset / 'lerobot'}", f"--dataset.episodes={episodes}",
                   "--policy.type=act", f"--policy.device={args.device}",
                   "--policy.push_to_hub=false", f"--batch_size={args.batch_size}",
                   f"--num_workers={args.num_workers}", f"--output_dir={folder}", *common,
                   *shlex.split(args.policy_args)]
    # One compute thread beside one data worker: on 2 cores this ran 9 steps/s where torch's
    # default threads with in-process loading ran 3 (the data loader holds half of each step).
    threads = {k: str(args.torch_threads) for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1", **threads}
    started = time.time()
    subprocess.run([sys.executable, "-m", "lerobot.scripts.lerobot_train", *command], env=env,
                   check=True)
    return time.time() - started


def evaluate(dataset: Path, info: dict, out: Path, args, obj: str | None = None) -> dict:
    """policy-eval of ``out``'s trained policy on ``obj`` (default: the dataset's one object),
    skipped when its report is there."""
    folder = out / f"eval_step{args.steps}"  # a longer training is evaluated again
    if obj is not None:
        folder = folder / obj
    report = folder / "report.json"
    if not report.is_file():
        subprocess.run([sys.executable, "-m", "pipeline", "policy-eval", "--robot",
                        info["robot"], "--object", obj or info["object"], "--policy",
                        str(out / "train"), "--episodes", str(args.episodes), "--seed",
                        str(args.eval_seed), "--pose-region", args.pose_region, "--dataset",
                        str(dataset), "--record", "2", "--device", args.device, "--out",
                        str(folder)], check=True)
    return json.loads(report.read_text())


def build_dataset(run: Path, evaluations: list[int], poses: int, folder: Path) -> Path:
    """``folder/dataset``: ``evaluations`` of ``run``'s search re-targeted to ``poses`` object
    poses, made by the pipeline's commands (each skips what is already current)."""
    import pandas as pd

    from pipeline.core.rundir import RunDir
    from pipeline.util.atomic import write_text

    generated = RunDir(run).generate
    manifest = json.loads(generated.manifest.read_text())
    successes = pd.read_csv(generated.successes)
    chosen = successes[successes["evaluation"].isin(evaluations)]
    missing = sorted(set(evaluations) - set(chosen["evaluation"]))
    if missing:
        raise SystemExit(f"--evaluations {missing}: not successes of {run}")
    table = folder / "grasps.csv"
    write_text(table, chosen.to_csv(index=False))
    k, config = str(len(chosen)), manifest["config"]
    common = ["--robot", config["robot"], "--object", config["object"], "--run-dir",
              str(folder / "run"), "--protocol", "fast", "--init-from", str(table),
              "--initial-population", k, "--budget", k, "--batch-size", k]
    replay = ["--poses", str(poses), "--robustness-trials", "0", "--workers", "2"]
    for command in (["generate"], ["replay", *replay],
                    ["export", *replay, "--dataset-dir", str(folder / "dataset")]):
        subprocess.run([sys.executable, "-m", "pipeline", *command, *common], check=True)
    return folder / "dataset"


def run_spec(spec: str) -> tuple[Path, list[int]]:
    """``RUN[:E1,E2]`` → (the run folder, the evaluations it names; empty: none)."""
    run, _, evaluations = spec.partition(":")
    return Path(run), [int(e) for e in evaluations.split(",") if e]


def build_merged(specs: list[str], k: int, poses: int, folder: Path, args) -> Path:
    """``folder/merged``: each ``RUN[:EVALS]`` of ``specs`` re-targeted into
    ``folder/<object>`` (``build_dataset``), merged into one dataset by ``pipeline merge``."""
    datasets = []
    for spec in specs:
        run, evaluations = run_spec(spec)
        manifest = json.loads((run / "generate" / "manifest.json").read_text())
        obj = manifest["config"]["object"]
        evaluations = evaluations or choose_grasps(run, k, folder / Path(obj).stem, args)
        print(f"policy_from_data: {obj}: evaluations {evaluations} of {run}", flush=True)
        datasets.append(build_dataset(run, evaluations, poses, folder / Path(obj).stem))
    merged = folder / "merged"
    sources = [(str(d.resolve()), file_sha256(d / "export_files.json")) for d in datasets]
    if _merged_from(merged) != sources:
        trained = sorted(str(t.parent) for t in folder.parent.glob("*/train"))
        if trained:  # resuming them on other data would mix two datasets in one policy
            raise SystemExit(f"the merged dataset would change, but {', '.join(trained)} "
                             f"trained on the one at {merged}: move them away or use "
                             f"another --out")
        subprocess.run([sys.executable, "-m", "pipeline", "merge", "--datasets",
                        ",".join(str(d) for d in datasets), "--out", str(merged)], check=True)
    return merged


def choose_grasps(run: Path, k: int, folder: Path, args) -> list[int]:
    """The ``k`` search evaluations of ``run`` to re-target, by ``--select``; a transfer
    screen's choice and table are kept in ``folder/screen.json`` and read back on a rerun of
    the same screen."""
    if args.select == "robust":
        return most_robust(run, k, args.one_cell, args.family, args.max_tilt)
    settings = {"run": str(run.resolve()), "k": k, "one_cell": args.one_cell,
                "family": args.family, "grasps": args.screen_grasps, "poses": args.screen_poses,
                # only when set: a screen made before the option existed is still read back
                **({"max_tilt": args.max_tilt} if args.max_tilt is not None else {})}
    screen = folder / "screen.json"
    earlier = json.loads(screen.read_text()) if screen.is_file() else {}
    if earlier.get("settings") == settings:
        return earlier["chosen"]
    chosen, table = most_transferable(run, k, args.one_cell, args.family, args.screen_grasps,
                                      args.screen_poses, max_tilt=args.max_tilt)
    write_json(screen, {"settings": settings, "chosen": chosen, **table})
    return chosen


def _merged_from(merged: Path) -> list[tuple[str, str]]:
    """The (dataset, its file list's SHA-256) a finished merge at ``merged`` was made of (none
    yet: empty), so a merge of other datasets or of re-exported ones is done again."""
    info = merged / "dataset_info.json"
    if not info.is_file():
        return []
    return [(str(Path(row["dataset"]).resolve()), row["export_files_sha256"])
            for row in json.loads(info.read_text())["sources"]]


def resting_pose_episodes(dataset: Path, train_split: list[int]) -> list[int]:
    """The train episodes that start from the object's resting pose (not re-targeted)."""
    import pandas as pd

    frame = pd.read_parquet(dataset / "lerobot" / "episodes_qd.parquet")
    if "pose" in frame:
        frame = frame[[not np.any(pose) for pose in frame["pose"]]]
    return sorted(set(frame["episode_index"].astype(int)) & set(train_split))


def _rows(results: Path) -> dict[str, dict]:
    """The rows of ``results.json`` by subset and object (none yet: empty)."""
    if not results.is_file():
        return {}
    return {f"{row['subset']}/{row.get('object')}": row
            for row in json.loads(results.read_text())["rows"]}


def main() -> None:
    from pipeline.validation.poses import DEFAULT_REGION

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset", type=Path, nargs="?", help="an exported dataset folder")
    parser.add_argument("--from-run", action="append", default=[], metavar="RUN[:E1,E2]",
                        help="build the dataset from this run's grasps; once per object for "
                             "a dataset of several (RUN:evaluations, or RUN alone: its "
                             "--grasps-per-object most robust)")
    parser.add_argument("--evaluations", default="", help="with one --from-run: which successes")
    parser.add_argument("--grasps-per-object", type=int, default=3,
                        help="with several --from-run: grasps re-targeted per object when "
                             "RUN names none (default %(default)s)")
    parser.add_argument("--one-cell", action="store_true",
                        help="with several --from-run: an object's grasps all from one success "
                             "cell (its most robust), not one per cell")
    parser.add_argument("--family", choices=("top", "oblique", "side"), default=None,
                        help="with several --from-run: only grasps whose fingers come from "
                             "this direction (pipeline/seeding/families.py), one strategy for "
                             "every object")
    parser.add_argument("--max-tilt", type=float, default=None, metavar="DEG",
                        help="with several --from-run: only grasps whose fingers point within "
                             "DEG of straight down at the grasp (--family top allows 30; one "
                             "object's tilted grasps beside the others' vertical ones were not "
                             "learnt)")
    parser.add_argument("--select", choices=("robust", "transfer"), default="robust",
                        help="with several --from-run: an object's grasps by their robustness "
                             "score, or by how many poses of a screen they grasp at "
                             "(benchmarks/policy_grasps.py)")
    parser.add_argument("--screen-grasps", type=int, default=24,
                        help="with --select transfer: the most robust grasps screened")
    parser.add_argument("--screen-poses", type=int, default=8,
                        help="with --select transfer: poses of the default region per grasp")
    parser.add_argument("--poses", type=int, default=100, help="with --from-run: poses per grasp")
    parser.add_argument("--demos", default="4,16,64",
                        help="numbers of train episodes ('all': the whole train split)")
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--save-freq", type=int, default=1000)
    parser.add_argument("--log-freq", type=int, default=100)
    parser.add_argument("--batch-size", type=int, default=32)
    parser.add_argument("--episodes", type=int, default=50, help="evaluation rollouts per n")
    parser.add_argument("--pose-region", default=DEFAULT_REGION)
    parser.add_argument("--seed", type=int, default=0, help="episode subset and training seed")
    parser.add_argument("--eval-seed", type=int, default=1000)
    parser.add_argument("--fixed-pose", action="store_true",
                        help="also train on the resting-pose train episodes only (baseline)")
    parser.add_argument("--num-workers", type=int, default=1, help="lerobot-train data workers")
    parser.add_argument("--torch-threads", type=int, default=1, help="training's compute threads")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--policy-args", default=SMALL_ACT,
                        help="lerobot-train policy flags (default: %(default)s)")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    if (args.dataset is None) == (not args.from_run):
        parser.error("give one of DATASET_DIR and --from-run RUN --evaluations ...")
    evaluations = [int(e) for e in args.evaluations.split(",") if e]
    several = len(args.from_run) > 1
    if several and evaluations:
        parser.error("with several --from-run, give each its evaluations as RUN:E1,E2")
    if len(args.from_run) == 1:
        run, inline = run_spec(args.from_run[0])
        args.from_run[0], evaluations = str(run), evaluations or inline
        if not evaluations:
            parser.error("--from-run needs --evaluations: the run's successes to re-target")
    out = args.out or Path("runs") / "policy_from_data" / (
        args.dataset.name if args.dataset else Path(args.from_run[0]).parent.name)
    if args.dataset is not None:
        dataset = args.dataset
    elif several:
        dataset = build_merged(args.from_run, args.grasps_per_object, args.poses, out / "data",
                               args)
    else:
        dataset = build_dataset(Path(args.from_run[0]), evaluations, args.poses, out / "data")
    info = json.loads((dataset / "dataset_info.json").read_text())
    #: a merged dataset's objects, each evaluated apart (None: the dataset's one object)
    objects = [row["object"] for row in info["objects"]] if "objects" in info else [None]
    train_split = json.loads((dataset / "lerobot" / "splits.json").read_text())["train"]
    order = [int(i) for i in np.random.default_rng(args.seed).permutation(train_split)]
    counts = {len(order) if k == "all" else min(int(k), len(order))
              for k in args.demos.split(",") if k}
    subsets = [(f"n{n}", sorted(order[:n])) for n in sorted(counts)]
    if args.fixed_pose:
        subsets.append(("fixed", resting_pose_episodes(dataset, train_split)))
    results = out / "results.json"
    rows = _rows(results)  # finished earlier, or by another process training other subsets
    for name, episodes in subsets:
        folder = out / name
        seconds = train(dataset, info, episodes, folder, args)
        for obj in objects:
            report = evaluate(dataset, info, folder, args, obj)
            row = {"subset": name, "object": report["object"], "demos": len(episodes),
                   "steps": args.steps, "train_seconds_this_run": round(seconds),
                   "settings": vars(args) | {"dataset": str(dataset), "out": str(out)},
                   **{k: report[k] for k in ("episodes", "successes", "success_rate",
                                             "success_ci95")}}
            # Re-read: another process may have written rows meanwhile.
            rows = _rows(results) | {f"{name}/{report['object']}": row}
            write_json(results, {"dataset": str(dataset), "rows": list(rows.values())})
    rows = list(rows.values())
    print("\n| subset | object | demos | steps | successes | rate | 95 % Wilson |\n"
          + "|---" * 7 + "|")
    for row in rows:
        low, high = row["success_ci95"]
        print(f"| {row['subset']} | {row.get('object', '')} | {row['demos']} | {row['steps']} | "
              f"{row['successes']}/{row['episodes']} | {row['success_rate']:.0%} | "
              f"[{low:.0%}, {high:.0%}] |")


if __name__ == "__main__":
    main()
