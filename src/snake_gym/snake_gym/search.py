"""``snake-gait-search``: CMA-ES over the gait family of :mod:`snake_gym.gait`, rollouts on Dask.

    snake-gait-search --config config/gait_search.yaml [--out DIR]
                      [--scheduler ADDRESS | --workers N] [--no-compare] [--quiet]

One config file (:class:`SearchConfig`, the shipped ``config/gait_search.yaml``) fixes
everything: the env (:class:`snake_gym.layout.EnvConfig`), the seed, the search box, the
start, the CMA-ES settings, the training episodes and the comparison's episodes. The same
config gives the same result files, bit for bit, whatever the cluster:

* CMA-ES is pycma's ask/tell (``cma.CMAEvolutionStrategy``, seeded with ``seed``) in the box's
  normalized coordinates z in [0, 1]^6, x = low + z (high - low) (pycma's bound handling);
* each generation's candidates are evaluated as one Dask task each, gathered in the order
  they were asked (a task's value does not depend on where or when it ran);
* a candidate's fitness is its mean return (:func:`episode_return`: the rewards of the
  Gymnasium env :class:`snake_gym.env.WheeledSnakeEnv`, the layouts of
  :mod:`snake_gym.layout`) over fixed training episodes: episode i draws mu and the goal
  heading from ``numpy.random.default_rng([seed, i])`` once per contact model, so both
  contact modes are trained on the same draws.

The cluster is the one the sweeps use (:func:`snake_study.sweep.connect`): a loopback
LocalCluster of ``--workers`` one-thread processes (default the CPU count), or the scheduler
at ``--scheduler`` / ``DASK_SCHEDULER_ADDRESS``.

Written to DIR (default ``runs/gait_search``):

* ``policy.yaml``: the best candidate's parameters (a :func:`snake_gym.gait.load_policy`
  file), its training return, and the config document it came from;
* ``curve.csv``: generation, evals, best, median, best_so_far, sigma (generation 0: the
  start alone);
* ``curve.png``: the learning curve;
* ``compare.csv`` and ``compare.md`` (unless ``--no-compare``): the learned gait, the
  serpenoid baseline and the paper's controller on the same held-out episodes
  (``compare.seeds`` x ``compare.contact_models``), scored by the same reward.

Exit codes: 0 done; 1 the cluster could not be reached or a task failed; 2 bad arguments or
a bad config.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from snake_sim.core import SimReport

from .env import WheeledSnakeEnv
from .gait import PARAM_NAMES, GaitError, GaitPolicy, gait_torques, params_from_mapping, save_policy
from .layout import EnvConfig, EnvConfigError, Episode, draw_episode

__all__ = [
    "COMPARE_KINDS",
    "CompareRow",
    "DEFAULT_OUT",
    "EpisodeResult",
    "SearchConfig",
    "SearchConfigError",
    "SearchResult",
    "build_parser",
    "compare_episodes",
    "episode_return",
    "evaluate_gait",
    "load_search_config",
    "main",
    "run_compare",
    "run_search",
    "search_config_from_mapping",
    "training_episodes",
    "write_compare",
    "write_search",
]

#: The controllers of the comparison: the learned gait and two of ``make_controller``'s kinds
#: (a baseline may be written ``KIND:TAU_MAX``: its own torque limit [N m]).
COMPARE_KINDS = ("learned", "serpenoid", "proposed")
#: Where the results go without ``--out``.
DEFAULT_OUT = Path("runs/gait_search")


class SearchConfigError(ValueError):
    """A bad gait-search config (the message names the key and the value)."""


# ------------------------------------------------------------------------------ config

@dataclass(frozen=True, eq=False)
class SearchConfig:
    """A gait search, validated (:func:`search_config_from_mapping`).

    Attributes:
        seed: seeds pycma and the training episodes (an integer >= 1).
        env: the env the rollouts run (episode length, contact models, mu and heading ranges,
            reward weights).
        generations: CMA-ES generations.
        popsize: candidates per generation (lambda).
        sigma0: CMA-ES initial step size in the box's normalized coordinates [-].
        low, high: (6,) the search box of the parameters (:data:`snake_gym.gait.PARAM_NAMES`).
        start: (6,) the first mean (inside the box).
        train_episodes: training episodes per contact model.
        compare_seeds: the comparison's episodes, one per seed and contact model.
        compare_models: the comparison's contact models (default the env's).
        compare_kinds: the controllers compared (from :data:`COMPARE_KINDS`).
        document: the config as read (written into the policy file).
    """

    seed: int
    env: EnvConfig
    generations: int
    popsize: int
    sigma0: float
    low: np.ndarray
    high: np.ndarray
    start: np.ndarray
    train_episodes: int
    compare_seeds: tuple[int, ...]
    compare_models: tuple[str, ...]
    compare_kinds: tuple[str, ...]
    document: Mapping[str, Any]


def _int(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise SearchConfigError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def _section(doc: Mapping[str, Any], name: str, keys: set[str]) -> Mapping[str, Any]:
    sec = doc.get(name, {})
    if not isinstance(sec, Mapping):
        raise SearchConfigError(f"{name} must be a mapping, got {sec!r}")
    unknown = sorted(set(sec) - keys)
    if unknown:
        raise SearchConfigError(f"{name}: unknown keys {unknown} (known: {sorted(keys)})")
    return sec


def _box(search: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    bounds = search.get("bounds")
    if not isinstance(bounds, Mapping) or set(bounds) != set(PARAM_NAMES):
        raise SearchConfigError(f"search.bounds must map each of {list(PARAM_NAMES)} to "
                                f"[low, high], got {bounds!r}")
    low, high = np.empty(len(PARAM_NAMES)), np.empty(len(PARAM_NAMES))
    for i, k in enumerate(PARAM_NAMES):
        b = bounds[k]
        ok = isinstance(b, Sequence) and len(b) == 2 and all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in b)
        if not ok or not b[0] < b[1]:
            raise SearchConfigError(f"search.bounds.{k} must be [low, high] with low < high, "
                                    f"got {b!r}")
        low[i], high[i] = b
    try:
        start = params_from_mapping(search.get("start"), source="search.start")
    except GaitError as exc:
        raise SearchConfigError(str(exc)) from None
    outside = [k for k, v, lo, hi in zip(PARAM_NAMES, start, low, high, strict=True)
               if not lo <= v <= hi]
    if outside:
        raise SearchConfigError(f"search.start is outside search.bounds for {outside}")
    return low, high, start


def search_config_from_mapping(doc: Mapping[str, Any]) -> SearchConfig:
    """A :class:`SearchConfig` from a document with ``seed``, ``env`` (EnvConfig fields),
    ``search`` and ``compare`` (config/gait_search.yaml). Raises :class:`SearchConfigError`."""
    if not isinstance(doc, Mapping):
        raise SearchConfigError(f"the config must be a mapping, got {doc!r}")
    unknown = sorted(set(doc) - {"seed", "env", "search", "compare"})
    if unknown:
        raise SearchConfigError(f"unknown top-level keys {unknown} (known: seed, env, search, "
                                "compare)")
    env_doc = _section(doc, "env", set(EnvConfig.__dataclass_fields__) - {"params", "_robot"})
    try:
        env = EnvConfig(**{k: tuple(v) if isinstance(v, list) else v
                           for k, v in env_doc.items()})
    except EnvConfigError as exc:
        raise SearchConfigError(f"env: {exc}") from None
    search = _section(doc, "search", {"generations", "popsize", "sigma0", "bounds", "start",
                                      "train_episodes"})
    compare = _section(doc, "compare", {"seeds", "controllers", "contact_models"})
    sigma0 = search.get("sigma0", 0.2)
    if isinstance(sigma0, bool) or not isinstance(sigma0, int | float) \
            or not 0.0 < sigma0 <= 1.0:
        raise SearchConfigError(f"search.sigma0 must be a number in (0, 1], got {sigma0!r}")
    seeds = compare.get("seeds", [101, 102, 103])
    if not isinstance(seeds, Sequence) or not seeds:
        raise SearchConfigError(f"compare.seeds must be a non-empty list, got {seeds!r}")
    kinds = tuple(compare.get("controllers", COMPARE_KINDS))
    if not kinds:
        raise SearchConfigError("compare.controllers must be a non-empty list")
    for k in kinds:
        _compare_kind(k, env)
    models = compare.get("contact_models", list(env.contact_models))
    try:
        models = env.replace(contact_models=tuple(models)).contact_models
    except EnvConfigError as exc:
        raise SearchConfigError(f"compare: {exc}") from None
    low, high, start = _box(search)
    return SearchConfig(
        seed=_int("seed", doc.get("seed", 1), 1), env=env,
        generations=_int("search.generations", search.get("generations", 20), 1),
        popsize=_int("search.popsize", search.get("popsize", 10), 2), sigma0=float(sigma0),
        low=low, high=high, start=start,
        train_episodes=_int("search.train_episodes", search.get("train_episodes", 2), 1),
        compare_seeds=tuple(_int("compare.seeds[]", s, 0) for s in seeds),
        compare_models=models, compare_kinds=kinds, document=doc)


def _compare_kind(spec: Any, env: EnvConfig) -> tuple[str, float]:
    """``(kind, tau_max_Nm)`` of a compared controller ``KIND`` or ``KIND:TAU_MAX`` (a
    baseline that clips its own torques below the env's bound). Raises
    :class:`SearchConfigError`."""
    kind, _, tau = str(spec).partition(":")
    if kind not in COMPARE_KINDS or (tau and kind == "learned"):
        raise SearchConfigError(f"compare.controllers: {spec!r} is not one of "
                                f"{list(COMPARE_KINDS)} (a baseline may add :TAU_MAX [N m])")
    if not tau:
        return kind, env.tau_max_Nm
    try:
        limit = float(tau)
    except ValueError:
        limit = math.nan
    if not 0.0 < limit <= env.tau_max_Nm:
        raise SearchConfigError(f"compare.controllers: {spec!r}: TAU_MAX must be a number in "
                                f"(0, env.tau_max_Nm = {env.tau_max_Nm:g}]")
    return kind, limit


def load_search_config(path: str | Path) -> SearchConfig:
    """:func:`search_config_from_mapping` of a YAML file; errors name the file."""
    import yaml

    try:
        doc = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise SearchConfigError(f"cannot read the config {str(path)!r}: {exc}") from exc
    try:
        return search_config_from_mapping(doc)
    except SearchConfigError as exc:
        raise SearchConfigError(f"{path}: {exc}") from None


# ----------------------------------------------------------------------------- rollouts

class EpisodeResult(NamedTuple):
    """One episode's return and its terms [m] (sums over its steps), its length and end."""

    return_m: float
    progress_m: float
    side_force_cost_m: float
    torque_cost_m: float
    steps: int
    ended: str


#: ``act(t_s, report, obs) -> tau`` (n-1,) [N m]: what a rollout asks at each step.
Act = Callable[[float, SimReport, np.ndarray], np.ndarray]


def episode_return(env: EnvConfig | WheeledSnakeEnv, episode: Episode, act: Act,
                   on_step: Callable[[SimReport, np.ndarray], None] | None = None
                   ) -> EpisodeResult:
    """Run one episode of the env (:class:`snake_gym.env.WheeledSnakeEnv`, or a new one of
    an :class:`EnvConfig`) with its draw fixed to ``episode``: at each step the action is
    ``act(t_s, report, obs)`` (the env clips it to the box), the env's reward is summed, and
    the episode runs until the env ends it (divergence, or truncation after ``episode_s``).
    ``on_step(report, tau)`` sees each step's starting state and the torque held over it.
    """
    if not isinstance(env, WheeledSnakeEnv):
        env = WheeledSnakeEnv(env)
    obs, _ = env.reset(options=episode._asdict())
    total = prog = side = torque = 0.0
    done, info = False, {"divergence": ""}
    while not done:
        rep = env.report
        action = act(rep.t_s, rep, obs)
        obs, r, terminated, truncated, info = env.step(action)
        if on_step is not None:
            on_step(rep, env.last_torque_Nm)
        total += r
        prog += info["progress_m"]
        side += info["side_force_cost_m"]
        torque += info["torque_cost_m"]
        done = terminated or truncated
    return EpisodeResult(total, prog, side, torque, env.steps, info["divergence"] or "truncated")


def gait_act(params: np.ndarray, tau_max_Nm: float) -> Act:
    """The act of the gait with ``params``: :func:`snake_gym.gait.gait_torques`."""
    p = np.asarray(params, dtype=np.float64)
    return lambda t_s, rep, obs: gait_torques(p, obs, t_s, tau_max_Nm)


def training_episodes(config: SearchConfig) -> list[Episode]:
    """The fixed training episodes: for i < ``train_episodes`` and each contact model, mu and
    the heading drawn from ``default_rng([seed, i])``."""
    out = []
    for i in range(config.train_episodes):
        for model in config.env.contact_models:
            one = config.env.replace(contact_models=(model,))
            out.append(draw_episode(one, np.random.default_rng([config.seed, i])))
    return out


def evaluate_gait(params: np.ndarray, config: EnvConfig, episodes: Sequence[Episode]
                  ) -> tuple[float, ...]:
    """The returns [m] of the gait with ``params`` (6,) over ``episodes`` (a Dask task)."""
    act = gait_act(params, config.tau_max_Nm)
    env = WheeledSnakeEnv(config)
    return tuple(episode_return(env, ep, act).return_m for ep in episodes)


# ------------------------------------------------------------------------------ search

@dataclass(frozen=True, eq=False)
class SearchResult:
    """What :func:`run_search` found: the best candidate, its training return and the curve
    (one row per generation: generation, evals, best, median, best_so_far, sigma; generation
    0 is the start alone)."""

    best_params: np.ndarray
    best_return_m: float
    best_generation: int
    curve: tuple[tuple[int, int, float, float, float, float], ...]


def _map(client, fn, items: Sequence[Any], *args) -> list[Any]:
    """``[fn(item, *args) for item in items]``, on the Dask ``client`` when given (results in
    the order of ``items``)."""
    if client is None:
        return [fn(item, *args) for item in items]
    futures = [client.submit(fn, item, *args, pure=False, retries=0) for item in items]
    return client.gather(futures)


def run_search(config: SearchConfig, client=None,
               say: Callable[[str], None] = lambda s: None) -> SearchResult:
    """CMA-ES (module docstring) for ``config.generations`` generations; the candidates of a
    generation on ``client`` (None: in this process, same results)."""
    import cma

    span = config.high - config.low
    opts = {"seed": config.seed, "popsize": config.popsize, "bounds": [0.0, 1.0],
            "verbose": -10, "verb_disp": 0, "verb_log": 0, "maxiter": config.generations}
    es = cma.CMAEvolutionStrategy(list((config.start - config.low) / span), config.sigma0, opts)
    episodes = training_episodes(config)
    # generation 0: the start alone (the curve's reference: the serpenoid baseline's return)
    f0 = float(np.mean(_map(client, evaluate_gait, [config.start], config.env, episodes)[0]))
    best_x, best_f, best_g = config.start.copy(), f0, 0
    curve, evals = [(0, 1, f0, f0, f0, float(es.sigma))], 1
    for g in range(1, config.generations + 1):
        zs = es.ask()
        xs = [config.low + np.clip(np.asarray(z, dtype=np.float64), 0.0, 1.0) * span
              for z in zs]
        returns = _map(client, evaluate_gait, xs, config.env, episodes)
        fit = [float(np.mean(r)) for r in returns]
        es.tell(zs, [-f for f in fit])
        evals += len(xs)
        i = int(np.argmax(fit))
        if fit[i] > best_f:
            best_x, best_f, best_g = xs[i].copy(), fit[i], g
        curve.append((g, evals, fit[i], float(np.median(fit)), best_f, float(es.sigma)))
        say(f"generation {g}/{config.generations}: best {fit[i]:.4f} m, median "
            f"{float(np.median(fit)):.4f} m, best so far {best_f:.4f} m")
    return SearchResult(best_x, best_f, best_g, tuple(curve))


def write_search(result: SearchResult, config: SearchConfig, out: Path,
                 figure: bool = True) -> None:
    """``out/policy.yaml``, ``out/curve.csv`` and (``figure``) ``out/curve.png``."""
    out.mkdir(parents=True, exist_ok=True)
    policy = GaitPolicy(result.best_params, config.env.tau_max_Nm, config.env.n_links,
                        config.env.lookahead_m)
    save_policy(out / "policy.yaml", policy, {
        "training_return_m": float(result.best_return_m),
        "generation": result.best_generation,
        "evals": result.curve[-1][1],
        "training_episodes": [ep._asdict() for ep in training_episodes(config)],
        "config": dict(config.document)})
    with (out / "curve.csv").open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(["generation", "evals", "best", "median", "best_so_far", "sigma"])
        for row in result.curve:
            w.writerow([row[0], row[1], *(repr(float(v)) for v in row[2:])])
    if figure:
        _curve_figure(result, config, out / "curve.png")


def _curve_figure(result: SearchResult, config: SearchConfig, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = np.array([r[:5] for r in result.curve], dtype=np.float64)
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    ax.plot(rows[:, 1], rows[:, 2], "o-", ms=3, label="generation's best")
    ax.plot(rows[:, 1], rows[:, 3], "s-", ms=3, label="generation's median")
    ax.plot(rows[:, 1], rows[:, 4], "k--", label="best so far")
    ax.axhline(rows[0, 2], color="gray", lw=0.8, label="start (generation 0)")
    ax.set_xlabel("candidates evaluated")
    ax.set_ylabel("mean training return [m]")
    ax.set_title(f"CMA-ES gait search: popsize {config.popsize}, seed {config.seed}, "
                 f"{len(training_episodes(config))} episodes of {config.env.episode_s:g} s "
                 f"({', '.join(config.env.contact_models)})", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


# ---------------------------------------------------------------------------- compare

class CompareRow(NamedTuple):
    """One episode of the comparison."""

    controller: str
    contact_model: str
    seed: int
    mu: float
    heading_rad: float
    result: EpisodeResult


def compare_episodes(config: SearchConfig) -> list[tuple[int, Episode]]:
    """(seed, episode) of the comparison: per seed and contact model, mu and the heading drawn
    from ``default_rng(seed)`` (both modes get the same draws)."""
    out = []
    for seed in config.compare_seeds:
        for model in config.compare_models:
            one = config.env.replace(contact_models=(model,))
            out.append((seed, draw_episode(one, np.random.default_rng(seed))))
    return out


def controller_act(spec: str, env: EnvConfig, episode: Episode,
                   params: np.ndarray | None = None) -> Act:
    """The act of one compared controller ``KIND[:TAU_MAX]``: the learned gait (``params``),
    or ``make_controller(KIND)`` with tau_max = TAU_MAX (default the env's bound) and the
    goal line as its path."""
    kind, tau_max = _compare_kind(spec, env)
    if kind == "learned":
        return gait_act(params, env.tau_max_Nm)
    from snake_controller.config import ControllerConfig
    from snake_controller.factory import make_controller
    from snake_controller.paths import LinePath

    psi = episode.heading_rad
    path = LinePath((0.0, 0.0), (math.cos(psi), math.sin(psi)))
    ctl = make_controller(kind, env.robot, ControllerConfig(tau_max_Nm=tau_max), path)
    return lambda t_s, rep, obs: ctl.compute(t_s, rep.theta, rep.r, rep.r_dot).tau_Nm


def _compare_task(job: tuple[str, int, Episode], env: EnvConfig, params: np.ndarray
                  ) -> CompareRow:
    kind, seed, ep = job
    res = episode_return(env, ep, controller_act(kind, env, ep, params))
    return CompareRow(kind, ep.contact_model, seed, ep.mu, ep.heading_rad, res)


def run_compare(config: SearchConfig, params: np.ndarray, client=None) -> list[CompareRow]:
    """Every controller of ``config.compare_kinds`` on every comparison episode."""
    jobs = [(k, seed, ep) for k in config.compare_kinds for seed, ep in compare_episodes(config)]
    return _map(client, _compare_task, jobs, config.env, np.asarray(params, dtype=np.float64))


def write_compare(rows: Sequence[CompareRow], out: Path) -> str:
    """``out/compare.csv`` (one row per episode) and ``out/compare.md`` (per controller and
    contact model: mean and standard deviation over the seeds); returns the table's text."""
    out.mkdir(parents=True, exist_ok=True)
    fields = EpisodeResult._fields
    with (out / "compare.csv").open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(["controller", "contact_model", "seed", "mu", "heading_rad", *fields])
        for r in rows:
            w.writerow([r.controller, r.contact_model, r.seed, repr(r.mu), repr(r.heading_rad),
                        *(repr(v) if isinstance(v, float) else v for v in r.result)])
    lines = ["| controller | contact | return [m] | progress [m] | side-force cost [m] | "
             "torque cost [m] | episodes (diverged) |", "|---|---|---|---|---|---|---|"]
    groups: dict[tuple[str, str], list[CompareRow]] = {}
    for r in rows:
        groups.setdefault((r.controller, r.contact_model), []).append(r)
    for (kind, model), grp in groups.items():
        cells = []
        for f in ("return_m", "progress_m", "side_force_cost_m", "torque_cost_m"):
            v = np.array([getattr(r.result, f) for r in grp])
            cells.append(f"{v.mean():.3f} ± {v.std():.3f}")
        diverged = sum(r.result.ended != "truncated" for r in grp)
        lines.append(f"| {kind} | {model} | " + " | ".join(cells) + f" | {len(grp)} "
                     f"({diverged}) |")
    text = "\n".join(lines) + "\n"
    (out / "compare.md").write_text(text)
    return text


# -------------------------------------------------------------------------------- CLI

def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``snake-gait-search``."""
    ap = argparse.ArgumentParser(
        prog="snake-gait-search",
        description="CMA-ES search of a serpenoid gait with steering on the learning env's "
                    "reward, rollouts on Dask; writes DIR/policy.yaml, curve.csv, curve.png "
                    "and the comparison with the baselines (docs/gait_search.md).")
    ap.add_argument("--config", type=Path, required=True, metavar="FILE",
                    help="the search (config/gait_search.yaml)")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, metavar="DIR",
                    help=f"output directory (default {DEFAULT_OUT})")
    where = ap.add_mutually_exclusive_group()
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="an existing Dask scheduler, tcp://HOST:PORT (default: "
                            "$DASK_SCHEDULER_ADDRESS, else a local cluster on loopback)")
    where.add_argument("--workers", type=_workers, default=None, metavar="N",
                       help="worker processes of the local cluster (default: the CPU count)")
    ap.add_argument("--no-compare", action="store_true", help="skip the comparison")
    ap.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    return ap


def _workers(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return n


def _warm_up(config: SearchConfig) -> None:
    """Compile the simulator's kernels here once (both contact modes): the workers then load
    numba's cache instead of compiling side by side."""
    env = config.env.replace(episode_s=config.env.control_period_s)
    for model in config.env.contact_models:
        episode_return(env, Episode(model, config.env.mu_range[0], 0.0),
                       gait_act(config.start, env.tau_max_Nm))


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``snake-gait-search``; returns the exit status."""
    from snake_study.sweep import DEFAULT_CONNECT_TIMEOUT_S, SweepError, connect

    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        config = load_search_config(args.config)
    except SearchConfigError as exc:
        ap.error(str(exc))
    if args.out.exists() and not args.out.is_dir():
        ap.error(f"argument --out: {str(args.out)!r} exists and is not a directory")
    scheduler = args.scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or None
    workers = args.workers or os.cpu_count() or 1
    say = (lambda s: None) if args.quiet else (
        lambda s: print(f"snake-gait-search: {s}", file=sys.stderr, flush=True))
    t0 = time.perf_counter()
    _warm_up(config)
    client = cluster = None
    try:
        client, cluster = connect(scheduler, workers, DEFAULT_CONNECT_TIMEOUT_S)
        say(f"{config.generations} generations x {config.popsize} candidates x "
            f"{len(training_episodes(config))} episodes of {config.env.episode_s:g} s on "
            + (f"scheduler {scheduler}" if scheduler else f"a local cluster of {workers}"))
        result = run_search(config, client, say)
        write_search(result, config, args.out)
        say(f"wrote {args.out / 'policy.yaml'} (training return {result.best_return_m:.4f} m)"
            f" after {time.perf_counter() - t0:.1f} s")
        if not args.no_compare:
            table = write_compare(run_compare(config, result.best_params, client), args.out)
            say(f"wrote {args.out / 'compare.md'} after {time.perf_counter() - t0:.1f} s\n"
                + table)
    except SweepError as exc:
        print(f"snake-gait-search: {exc}", file=sys.stderr)
        return 1
    except Exception as exc:  # noqa: BLE001 - a rollout task failed on a worker: named, exit 1
        print(f"snake-gait-search: a rollout failed: {type(exc).__name__}: {exc}",
              file=sys.stderr)
        return 1
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
