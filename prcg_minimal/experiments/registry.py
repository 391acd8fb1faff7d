"""The one registry of the harness: tasks, methods (and how each is reported), figures, their comparisons, and the
name of a run. Everything that lists tasks, methods, labels or a figure's runs reads it from here.

Project dependencies: prcg_minimal.swap (PRCGConfig and its default K), .rcg (RCGConfig, PAPER_FILTER), .ppo
(PPOConfig); envs (registration of the prcg/ tasks).

    task     env id                fidelity
    point    prcg/Point-v0         -
    grasp    prcg/KukaGrasp-v0     kinematic (training default) | physics
    door     prcg/KukaDoor-v0      kinematic | physics
    key      prcg/KukaKey-v0       kinematic | physics
    pointmaze prcg/PointMaze-v0    -  (Gymnasium-Robotics' U-maze through envs/start_state.py)
    maze-park prcg/PointMazeMediumPark-v0  -  (the Medium maze; success: stopped in the goal disc)
    maze-large prcg/PointMazeLarge-v0      -  (the Large maze; success: in the goal disc)

    method     models            exchange every K iterations           reported by     label (the paper's name)
    rcg        1                 none (RCG, Florensa et al. 2017)       the one model   RCG
    prcg       m (even)          swap critics                           best of m       PRCG(m,K)
    prcg-i     m (even)          swap start pools                       best of m       PRCG(m,K)-i
    prcg-ci    m (even)          swap critics, one pool                 best of m       PRCG(m,K)-ci
    rcg-ci     m                 none, one pool                         best of m       RCG(m)-ci
    rcg-best   m (default 4)     none (a control: PRCG's best-of-m      best of m       RCG best-of-m
                                 without any swap)
    ensemble   2                 none                                   the mean of     Ensemble(2)
                                                                        the two actors
    arcg       m (default 2)     A3C-style sync through a global        the global      ARCG(m,K)
                                 model, K default 10                    model

"Best of m" is the model with the highest success on the selection episodes (PRCG Sec. 4.2; evaluate.py keeps
them apart from the test episodes).
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import gymnasium as gym

import envs  # noqa: F401  (registers the prcg/ tasks)
from prcg_minimal import ppo, rcg, swap

TASKS = {"point": "prcg/Point-v0", "grasp": "prcg/KukaGrasp-v0", "door": "prcg/KukaDoor-v0",
         "key": "prcg/KukaKey-v0", "pointmaze": "prcg/PointMaze-v0", "maze-park": "prcg/PointMazeMediumPark-v0",
         "maze-large": "prcg/PointMazeLarge-v0"}
MAZES = ("pointmaze", "maze-park", "maze-large")  # the U-maze; the Medium maze, parking; the Large maze, reaching
PLANAR = ("point", *MAZES)  # tasks with one fidelity, whose starts begin with the point's x, y
PAPER_ITERATIONS = {"point": 100, "grasp": 500, "door": 200, "key": 200, **{t: 100 for t in MAZES}}  # mazes: ours
# Where a task departs from the RCGConfig / PPOConfig defaults. The KUKA tasks and the point task take PRCG Sec. 5.1's
# filter (rcg.PAPER_FILTER: the band 0.93 < R < 0.96 for a 10-step horizon, walks that stop at a success). The mazes
# keep the defaults' band and walks (Florensa et al. 2017: 0.1 < R < 0.9, walks through the goal disc) with Gaussian
# walk noise of sigma 1 (clipped to the action box), fewer walk states per call, and small nets (a 6-number
# observation); docs/design.md says why.
TASK_RCG = {**{t: dict(rcg.PAPER_FILTER) for t in ("point", "grasp", "door", "key")},
            **{t: {"sigma": 1.0, "n_visited": 2000} for t in MAZES}}
TASK_PPO = {t: {"hidden": (64, 64)} for t in MAZES}


@dataclass(frozen=True)
class Method:
    """One entry of the registry: how a method name maps onto swap.PRCGConfig, how it is reported, its label."""

    strategy: str
    """swap.STRATEGIES entry."""
    m: int | None
    """The fixed or default number of models (None: 4)."""
    K: int | None
    """The default exchange period (None: PRCGConfig's K; unused by methods that never exchange)."""
    label: str
    """Format of the paper's name, with {m} and {K}."""
    reported: str = "best"
    """The policy the method is judged by: "best" (of its m on the selection episodes; the one model where m is 1),
    "ensemble" (the mean of its actors' mean actions, named "ens") or "global" (ARCG's global model)."""
    fixed_m: bool = False
    """True where m cannot be changed (RCG: 1; the ensemble: 2)."""


METHODS = {"rcg": Method("none", 1, None, "RCG", fixed_m=True),
           "prcg": Method("critics", 4, swap.PRCGConfig.K, "PRCG({m},{K})"),
           "prcg-i": Method("pools", 4, swap.PRCGConfig.K, "PRCG({m},{K})-i"),
           "prcg-ci": Method("common-critics", 4, swap.PRCGConfig.K, "PRCG({m},{K})-ci"),
           "rcg-ci": Method("common-none", 4, None, "RCG({m})-ci"),
           "rcg-best": Method("none", 4, None, "RCG best-of-{m}"),
           "ensemble": Method("none", 2, None, "Ensemble(2)", reported="ensemble", fixed_m=True),
           "arcg": Method("none", 2, 10, "ARCG({m},{K})", reported="global")}
REPORTED_NAME = {"ensemble": "ens", "global": "global"}  # the policy name a combined policy is stored under


def method(name: str) -> Method:
    if name not in METHODS:
        raise ValueError(f"method must be one of {sorted(METHODS)}; got {name!r}")
    return METHODS[name]


def label(name: str, m: int | None = None, K: int | None = None) -> str:
    """The paper's name of a method with m models and exchange period K: RCG, PRCG(4,20), RCG(4)-ci, ..."""
    spec = method(name)
    return spec.label.format(m=m if m is not None else spec.m, K=K if K is not None else (spec.K or swap.PRCGConfig.K))


def env_fn_for(task: str, fidelity: str = "kinematic"):
    if task not in TASKS:
        raise ValueError(f"task must be one of {sorted(TASKS)}; got {task!r}")
    if fidelity not in ("kinematic", "physics"):
        raise ValueError(f"fidelity must be 'kinematic' or 'physics'; got {fidelity!r}")
    kw = {} if task in PLANAR else {"fidelity": fidelity}
    return lambda: gym.make(TASKS[task], **kw)


def rcg_config(task: str, tiny: bool = False) -> rcg.RCGConfig:
    """The RCG settings of a task: the defaults (or the tiny preset) with the task's departures (TASK_RCG)."""
    if task not in TASKS:
        raise ValueError(f"task must be one of {sorted(TASKS)}; got {task!r}")
    over = TASK_RCG.get(task, {})
    if tiny:  # the tiny preset keeps its small sizes; a task's band and walk rule still apply
        over = {k: v for k, v in over.items() if k != "n_visited"}
        return rcg.RCGConfig.tiny(**over)
    return rcg.RCGConfig(**over)


def ppo_config(task: str, tiny: bool = False, bootstrap_truncation: bool = False) -> ppo.PPOConfig:
    """The PPO settings of a task (TASK_PPO over the defaults or the tiny preset); bootstrap_truncation False makes
    T_max the task's horizon (runs.train_run)."""
    if task not in TASKS:
        raise ValueError(f"task must be one of {sorted(TASKS)}; got {task!r}")
    over = {**TASK_PPO.get(task, {}), "bootstrap_truncation": bootstrap_truncation}
    if tiny:  # the tiny preset keeps its small nets
        return ppo.PPOConfig.tiny(**{k: v for k, v in over.items() if k != "hidden"})
    return ppo.PPOConfig(**over)


def method_config(name: str, m: int | None, K: int | None, iterations: int) -> swap.PRCGConfig:
    """The PRCGConfig a method name stands for; m and K None take the method's defaults."""
    spec = method(name)
    if spec.fixed_m and m not in (None, spec.m):
        raise ValueError(f"--m must be {spec.m} for method {name!r} (got {m}); "
                         "for RCG with several models and one pool use rcg-ci")
    m = spec.m if spec.fixed_m or m is None else m
    K = K if K is not None else (spec.K or swap.PRCGConfig.K)
    return swap.PRCGConfig(m=m, K=K, strategy=spec.strategy, iterations=iterations)


# ---------------------------------------------------------------------------------------------------
# Figures: their runs and the paper's claims as differences a - b over the experiments each names
# ---------------------------------------------------------------------------------------------------
K_PAPER = swap.PRCGConfig.K    # the paper's exchange period, 20 (PRCG Sec. 5.2)
K_ARCG = METHODS["arcg"].K     # ARCG's synchronisation period, 10
MAIN = [("rcg", 1, None), ("prcg", 2, K_PAPER), ("prcg", 4, K_PAPER)]
FIGURES = {
    "rcg_bias": {"tasks": ("grasp",), "methods": [("rcg", 1, None)]},
    # the control RCG best-of-4 (4 RCG pools, no swaps) tells how much of the spread is having 4 pools at all
    "initial_positions": {"tasks": ("grasp", "door", "key"), "methods": MAIN + [("rcg-best", 4, None)]},
    "learning_curves": {"tasks": ("grasp", "door", "key"),
                        "methods": MAIN + [("ensemble", 2, None), ("arcg", 2, K_ARCG), ("rcg-best", 4, None)]},
    "parameter_search": {"tasks": ("grasp", "door", "key"), "iterations": 100,
                         "methods": [("rcg", 1, None)] + [("prcg", 4, k) for k in (5, 10, 20, 50)]},
    "training_strategies": {"tasks": ("grasp", "door", "key"),
                            "methods": [("prcg", 4, K_PAPER), ("prcg-i", 4, K_PAPER), ("prcg-ci", 4, K_PAPER),
                                        ("rcg-ci", 4, None)]},
}
# the compared arms by the names their configs give them (label), so that a changed K renames them everywhere
_RCG, _BEST4 = label("rcg"), label("rcg-best", 4)
_PRCG2, _PRCG4 = label("prcg", 2, K_PAPER), label("prcg", 4, K_PAPER)
COMPARE = {
    "initial_positions": [(_PRCG4, _RCG, (2, 3, 5, 6)), (_PRCG2, _RCG, (2, 3, 5, 6)),
                          (_PRCG4, _BEST4, (2, 3, 5, 6))],  # the control: 4 pools without swaps
    "learning_curves": [(_PRCG4, _RCG, (2, 3, 5, 6)), (_PRCG2, _RCG, (2, 3, 5, 6)),
                        (_PRCG4, label("ensemble"), (1, 2, 3, 4, 5, 6)),
                        (_PRCG4, label("arcg", 2, K_ARCG), (1, 2, 3, 4, 5, 6)),
                        # the control: does swapping add anything to training 4 models and keeping the best?
                        (_PRCG4, _BEST4, (2, 3, 5, 6)),
                        # having four models without any swap, against one
                        (_BEST4, _RCG, (2, 3, 5, 6))],
    "parameter_search": [(label("prcg", 4, k), _RCG, (4, 5)) for k in (5, 10, 20, 50)],
    "training_strategies": [(_PRCG4, label("prcg-i", 4, K_PAPER), (3, 6)),
                            (_PRCG4, label("prcg-ci", 4, K_PAPER), (3, 6)),
                            (_PRCG4, label("rcg-ci", 4), (3, 6))],
}


# Runs that set RCG fields over the task's, named by a suffix (docs/design.md, section 5c, "What carries R"): the
# start estimate R(pi, s0) with lambda 0, at the task's band and at the defaults' band (0.1, 0.9)
VARIANTS = {"": {}, "lam0": {"start_lam": 0.0}, "lam0wide": {"start_lam": 0.0, "r_min": 0.1, "r_max": 0.9}}


@dataclass(frozen=True)
class RunSpec:
    """One training run: a method on a task with one seed. Its name is the folder it lives in."""

    task: str
    method: str
    m: int
    K: int | None
    iterations: int
    seed: int
    tiny: bool = False  # tiny networks and curriculum (tests)
    variant: str = ""   # a VARIANTS key: RCG fields over the task's

    def __post_init__(self):
        if self.variant not in VARIANTS:
            raise ValueError(f"variant must be one of {sorted(VARIANTS)}; got {self.variant!r}")

    @property
    def rcg_overrides(self) -> dict:
        """The RCGConfig fields this run sets over its task's (runs.train_run's rcg_overrides)."""
        return dict(VARIANTS[self.variant])

    @property
    def label(self) -> str:
        """The paper's name: RCG, PRCG(4,20), PRCG(4,20)-i, RCG(4)-ci, Ensemble(2), ARCG(2,10)."""
        return label(self.method, self.m, self.K)

    @property
    def name(self) -> str:
        k = f"-K{self.K}" if self.K is not None else ""
        tiny, variant = "_tiny" if self.tiny else "", f"_{self.variant}" if self.variant else ""
        return f"{self.task}_{self.method}-m{self.m}{k}_it{self.iterations}_s{self.seed}{variant}{tiny}"

    @classmethod
    def parse(cls, name: str) -> RunSpec:
        """The RunSpec of a run name (TASK_METHOD-mM[-KK]_itI_sS[_VARIANT][_tiny]); ValueError naming it
        otherwise."""
        variants = "|".join(sorted((v for v in VARIANTS if v), key=len, reverse=True))
        match = re.fullmatch(rf"([a-z]+)_([a-z-]+?)-m(\d+)(?:-K(\d+))?_it(\d+)_s(\d+)(?:_({variants}))?(_tiny)?",
                             name)
        spec = None
        if match is not None and match[1] in TASKS and match[2] in METHODS:
            spec = cls(match[1], match[2], int(match[3]), int(match[4]) if match[4] else None, int(match[5]),
                       int(match[6]), bool(match[8]), match[7] or "")
        if spec is None or spec.name != name:
            raise ValueError(f"not a run name (TASK_METHOD-mM[-KK]_itI_sS[_VARIANT]): {name!r}")
        return spec
