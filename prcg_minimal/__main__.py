"""Command line: `python -m prcg_minimal COMMAND ...`. It only parses arguments and calls the modules.

    demo       the main job in a few minutes: PRCG(4, 20) on the kinematic door task, 40 iterations;
               writes runs/demo/{config.json, progress.csv, checkpoint.pt, initial_positions.png,
               learning_curves.png}
    demo-ppo   PPO on InvertedPendulum-v5 for a short budget; writes runs/demo-ppo/{config.json,
               progress.csv, learning_curve.png}
    train      one method on one task into a run folder (config.json, progress.csv, checkpoint.pt);
               --resume continues it from its checkpoint
    evaluate   the six test experiments for a run folder's final models: from its checkpoint.pt
               (evaluation_<fidelity>.csv there), or else from its policies.npz (printed; a CSV only to --out)
    render     one test episode of one policy (checkpoint.pt or policies.npz) as a GIF
    reproduce  train (or resume), evaluate and aggregate the runs of one paper figure into results/;
               --backend ray runs each run as a Ray task (cluster.py)

Every command trains through the one path (swap.py, rcg.py, lanes.py, ppo.py); --workers places the learners in
worker processes.

    python -m prcg_minimal train --task grasp --method prcg --m 4 --K 20 --iterations 500 --seed 0 --out runs/NAME
    python -m prcg_minimal evaluate --run runs/NAME --episodes 100 [--fidelity physics] [--model 0]
    python -m prcg_minimal render --run results/runs/NAME --experiment 3 [--model ens] [--out ep.gif]
    python -m prcg_minimal reproduce learning_curves --seeds 5 [--backend ray --address auto]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _demo(args) -> None:
    import torch

    from prcg_minimal.experiments import demo

    torch.set_num_threads(1)
    print(f"demo: PRCG(4,20) on the kinematic {args.task} task, {args.iterations} iterations, seed {args.seed} "
          f"-> {args.out}/")
    demo.demo(args.out, iterations=args.iterations, seed=args.seed, task=args.task,
              n_workers=args.workers)


def _demo_ppo(args) -> None:
    import gymnasium as gym
    import torch

    from prcg_minimal import plain_ppo, ppo
    from prcg_minimal.experiments import plots

    torch.set_num_threads(1)
    out = Path(args.out)
    print(f"demo: PPO (paper settings) on InvertedPendulum-v5, {args.steps} env steps, seed {args.seed} -> {out}/")
    plain_ppo.train(ppo.PPOConfig(), lambda: gym.make("InvertedPendulum-v5"), seed=args.seed, total_steps=args.steps,
                    eval_every=5000, out_dir=out)
    png = plots.learning_curve_png(out / "progress.csv", out / "learning_curve.png",
                                   title=f"PPO on InvertedPendulum-v5 (seed {args.seed})")
    print(f"wrote {out / 'config.json'}, {out / 'progress.csv'}, {png}")


def _train(args) -> None:
    import torch

    from prcg_minimal.experiments import runs

    torch.set_num_threads(1)
    runs.train_run(args.task, args.method, args.out, seed=args.seed, m=args.m, K=args.K, iterations=args.iterations,
                   fidelity=args.fidelity, resume=args.resume, eval_every=args.eval_every,
                   eval_episodes=args.eval_episodes, checkpoint_every=args.checkpoint_every, tiny=args.tiny,
                   stop_after=args.stop_after, bootstrap_truncation=args.bootstrap_truncation,
                   n_workers=args.workers,
                   rcg_overrides={k: v for k, v in (("start_lam", args.start_lam), ("r_min", args.r_min),
                                                    ("r_max", args.r_max)) if v is not None})


def _evaluate(args) -> None:
    import torch

    from prcg_minimal.experiments import replay

    torch.set_num_threads(1)
    replay.evaluate_run_folder(args.run, n_episodes=args.episodes, fidelity=args.fidelity, model=args.model,
                               out=args.out, select_episodes=args.select_episodes)


def _render(args) -> None:
    import torch

    from prcg_minimal.experiments import replay

    torch.set_num_threads(1)
    replay.render_episode(args.run, model=args.model, experiment=args.experiment, fidelity=args.fidelity,
                          out=args.out, select_episodes=args.select_episodes)


def _reproduce(args) -> None:
    import torch

    from prcg_minimal.experiments import registry, reproduce

    torch.set_num_threads(1)
    figs = sorted(registry.FIGURES) if args.figure == "all" else [args.figure]
    tasks = args.tasks.split(",") if args.tasks else None
    kw = dict(seeds=args.seeds, tasks=tasks, runs_root=args.runs, results_root=args.results, episodes=args.episodes,
              physics_episodes=args.physics_episodes, iterations=args.iterations, tiny=args.tiny,
              first_seed=args.first_seed)
    if args.backend == "ray" and not args.no_train:
        from prcg_minimal.experiments import cluster

        for fig in figs:
            cluster.reproduce_ray(fig, address=args.address, cpus_per_run=args.cpus_per_run, **kw)
        return
    for fig in figs:
        reproduce.reproduce(fig, train_runs=not args.no_train, **kw)


def _queue(args) -> None:
    import torch

    from prcg_minimal.experiments import reproduce

    torch.set_num_threads(1)
    names = [n.strip() for n in open(args.file).read().split() if n.strip()] if args.file else args.names
    if not names:
        raise ValueError("queue: give run names or --file")
    reproduce.queue(names, runs_root=args.runs, results_root=args.results)


def _maze(args) -> None:
    import torch

    from prcg_minimal.experiments import own_task

    torch.set_num_threads(1)
    arms = args.arms.split(",") if args.arms else tuple(own_task.ARMS)
    bad = [a for a in arms if a not in own_task.ARMS]
    if bad:
        raise ValueError(f"--arms must name arms of {sorted(own_task.ARMS)}; got {bad}")
    runs, results = args.runs or f"runs/{args.task}", args.results or f"results/{args.task}"
    if not args.summarize_only:
        own_task.sweep(args.seeds, runs, budget=args.budget or own_task.BUDGET, arms=arms, task=args.task)
    arms, diffs = own_task.summarize_folder(runs, results, task=args.task)

    def span(r, k):  # an interval, or a word where there are too few runs for one
        lo, hi = (r[f"{k}low"], r[f"{k}high"]) if k else (r["ci_low"], r["ci_high"])
        sign = "" if k else "+"  # rates unsigned, differences signed
        if lo == "":  # too few runs for an interval, or every resample equal
            return f"({r[f'{k}note'] if k else r['verdict']})"
        return f"[{lo:{sign}.2f}, {hi:{sign}.2f}]"
    for r in arms:
        print(f"{r['label']:24s} runs {r['runs']}: far {r['far']:.2f} {span(r, 'far_')} (runs {r['far_runs']}) "
              f"uniform {r['uniform']:.2f} {span(r, 'uniform_')}; far start solved {r['far_fixed_solved']}/{r['runs']}")
    for d in diffs:
        print(f"{d['a']} - {d['b']} ({d['score']}): {d['iqm_diff']:+.2f} {span(d, '')} {d['verdict']}")


def _positive(text: str) -> int:
    v = int(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {v}")
    return v


def _nonneg(text: str) -> int:
    v = int(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {v}")
    return v


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m prcg_minimal", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    d = sub.add_parser("demo", help="PRCG(4,20) on the kinematic door task for a few minutes, with plots")
    d.add_argument("--iterations", type=_positive, default=40)
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--task", default="door", choices=["grasp", "door", "key", "point"])
    d.add_argument("--out", default="runs/demo")
    d.add_argument("--workers", type=_positive, default=1,
                   help="processes holding the 4 learners (1, 2 or 4; make demo uses 2)")
    d.set_defaults(fn=_demo)
    d = sub.add_parser("demo-ppo", help="train PPO on InvertedPendulum-v5 briefly and plot its learning curve")
    d.add_argument("--steps", type=_positive, default=30_000, help="env steps (default 30000, about 20 s)")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--out", default="runs/demo-ppo")
    d.set_defaults(fn=_demo_ppo)

    from prcg_minimal.evaluate import SELECT_EPISODES
    from prcg_minimal.experiments.registry import METHODS, TASKS  # cheap: names only

    t = sub.add_parser("train", help="train a method on a task into a run folder")
    t.add_argument("--task", required=True, choices=sorted(TASKS))
    t.add_argument("--method", required=True, choices=sorted(METHODS))
    t.add_argument("--m", type=_positive, default=None, help="number of models (method default if omitted)")
    t.add_argument("--K", type=_positive, default=None,
                   help="exchange every K iterations (default: the method's own, registry.METHODS: swap.PRCGConfig's "
                        "K for the prcg methods)")
    t.add_argument("--iterations", type=_positive, default=None, help="default: the paper's (grasp 500, door/key 200)")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--out", required=True, help="run folder")
    t.add_argument("--fidelity", choices=["kinematic", "physics"], default="kinematic")
    t.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt")
    t.add_argument("--eval-every", type=_nonneg, default=10,
                   help="evaluate Experiments 1-6 every N iterations (0: off)")
    t.add_argument("--eval-episodes", type=_positive, default=10)
    t.add_argument("--checkpoint-every", type=_nonneg, default=25)
    t.add_argument("--stop-after", type=_positive, default=None, help="stop after this iteration (resume later)")
    t.add_argument("--tiny", action="store_true", help="tiny networks and curriculum (smoke tests)")
    t.add_argument("--workers", type=_positive, default=1,
                   help="processes for the m learners (a divisor of m; 2 on a 2-core machine; not -ci or arcg)")
    t.add_argument("--start-lam", type=float, default=None,
                   help="lambda of the start estimate R(pi, s0) (RCGConfig.start_lam; default: PPO's lambda)")
    t.add_argument("--r-min", type=float, default=None, help="R_min of the start filter (default: the task's)")
    t.add_argument("--r-max", type=float, default=None, help="R_max of the start filter (default: the task's)")
    t.add_argument("--bootstrap-truncation", action="store_true",
                   help="bootstrap V(s_T) at the time limit (default: T_max is the task's horizon, as in the paper)")
    t.set_defaults(fn=_train)
    e = sub.add_parser("evaluate", help="evaluate a run folder's final models on Experiments 1-6")
    e.add_argument("--run", required=True)
    e.add_argument("--episodes", type=_positive, default=100)
    e.add_argument("--fidelity", choices=["kinematic", "physics"], default=None, help="default: the run's")
    e.add_argument("--model", default=None, help="only this policy ('0', '1', 'ens', 'global', ...); default: all")
    e.add_argument("--out", default=None, help="CSV for a policies.npz evaluation (default: print only)")
    e.add_argument("--select-episodes", type=_positive, default=SELECT_EPISODES,
                   help=f"selection episodes per level for a best-of-m choice from a checkpoint (default "
                        f"{SELECT_EPISODES}, as the export and `render` choose); never test episodes")
    e.set_defaults(fn=_evaluate)
    e = sub.add_parser("render", help="one test episode of a run folder's policy as a GIF")
    e.add_argument("--run", required=True, help="run folder with checkpoint.pt or policies.npz")
    e.add_argument("--model", default=None, help="policy name (default: the reported one)")
    e.add_argument("--experiment", type=int, default=1, help="1..6: the episode starts at its first test start")
    e.add_argument("--fidelity", choices=["kinematic", "physics"], default=None, help="default: the run's")
    e.add_argument("--out", default=None, help="GIF path (default: RUNNAME_MODEL_expE.gif here)")
    e.add_argument("--select-episodes", type=_positive, default=SELECT_EPISODES,
                   help=f"selection episodes per level for a best-of-m choice from a checkpoint (default "
                        f"{SELECT_EPISODES}, as the export and `evaluate` choose)")
    e.set_defaults(fn=_render)
    r = sub.add_parser("reproduce", help="train/resume, evaluate and plot the runs of one figure (notebooks 03-07)")
    r.add_argument("figure", choices=["rcg_bias", "initial_positions", "learning_curves", "parameter_search",
                                      "training_strategies", "all"])
    r.add_argument("--seeds", type=_positive, default=3,
                   help="train seeds 0..N-1 (default 3); every exported seed is aggregated")
    r.add_argument("--first-seed", type=_nonneg, default=0,
                   help="train only seeds FIRST..N-1 (e.g. a second process on another core); all are aggregated")
    r.add_argument("--tasks", default=None, help="comma-separated subset of the figure's tasks (default: all)")
    r.add_argument("--no-train", action="store_true", help="only aggregate the runs already exported to results/")
    r.add_argument("--runs", default="runs/full", help="where run folders (checkpoints) live")
    r.add_argument("--results", default="results", help="where the small CSVs and PNGs go")
    r.add_argument("--episodes", type=_positive, default=100, help="final test episodes per experiment (kinematic)")
    r.add_argument("--physics-episodes", type=_nonneg, default=20,
                   help="final test episodes per experiment in physics fidelity for the main methods (0: skip)")
    r.add_argument("--iterations", type=_positive, default=None, help="override the paper's iteration counts")
    r.add_argument("--tiny", action="store_true", help="tiny networks and curriculum (smoke tests)")
    r.add_argument("--backend", choices=["serial", "ray"], default="serial",
                   help="serial: the runs one after another in this process; ray: one Ray task per run "
                        "(pip install -r requirements-cluster.txt)")
    r.add_argument("--address", default=None,
                   help="ray backend: join this cluster ('auto' or HOST:PORT); default: a local Ray for this call")
    r.add_argument("--cpus-per-run", type=_positive, default=1, help="ray backend: CPUs reserved per run")
    r.set_defaults(fn=_reproduce)

    q = sub.add_parser("queue", help="train and export a list of runs by name, one after the other")
    q.add_argument("names", nargs="*", help="run names, e.g. key_prcg-m4-K20_it200_s5")
    q.add_argument("--file", default=None, help="a text file of run names (whitespace-separated)")
    q.add_argument("--runs", default="runs/full", help="where run folders (checkpoints) live")
    q.add_argument("--results", default="results", help="where results/runs/NAME/ exports go")
    q.set_defaults(fn=_queue)
    z = sub.add_parser("maze", help="a maze result: PPO from the far start, PPO from uniform starts, RCG and "
                                    "PRCG(4,20) at one budget of env steps (results/TASK)")
    z.add_argument("--task", default="pointmaze", choices=["pointmaze", "maze-park", "maze-large"],
                   help="pointmaze: the U-maze; maze-park: the Medium maze, stopped in the goal disc; maze-large: "
                        "the Large maze, reaching the goal disc")
    z.add_argument("--seeds", type=_nonneg, nargs="+", default=[0, 1, 2, 3, 4], help="seeds to train (default 0-4)")
    z.add_argument("--budget", type=_positive, default=None, help="env steps per run (default own_task.BUDGET)")
    z.add_argument("--runs", default=None, help="where the run folders go (default runs/TASK)")
    z.add_argument("--results", default=None, help="where runs.csv, arms.csv, compare.csv go (default results/TASK)")
    z.add_argument("--arms", default=None, help="comma-separated arms to train (default all: ppo-far,ppo-uniform,"
                                                "rcg,prcg)")
    z.add_argument("--summarize-only", action="store_true", help="train nothing; summarize the run folders")
    z.set_defaults(fn=_maze)
    args = ap.parse_args(argv)
    try:
        args.fn(args)
    except (ValueError, FileNotFoundError) as err:  # bad input: one clear line, exit status 2
        ap.exit(2, f"{ap.prog} {args.command}: error: {err}\n")


if __name__ == "__main__":
    main(sys.argv[1:])
