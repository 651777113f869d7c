"""The robust task's PPO learning curve: PPO trained in stages, its policy evaluated on held-out pairs.

For ``GivenBuildingRobust-v0`` (:attr:`studies.method_comparison_config.ComparisonConfig.ppo`), PPO
(:mod:`agents.sb3_train`, ``gym.make`` of the task, drawing bed and scenario per episode from the
search beds) is trained for ``ppo_episodes`` simulations; every ``curve_every`` episodes its
deterministic policy is evaluated on the held-out (bed, scenario draw) pairs: bed s runs
``shake_env.tasks.draw_scenario(list, s)``, the policy sees that draw's observation, and its action's
design runs on bed s under that draw. :func:`learning_curve` trains and evaluates (resumable: an SB3
checkpoint, a snapshot per curve point, the stored held-out rows), :func:`learning_curve_rows`
and :func:`learning_curve_table` make its table and :func:`plot_learning_curve` its figure
(``learning_curve.png``), each point set against the lines :func:`studies.method_comparison.run`
passes: the best single design CMA-ES finds with as many simulations, No-ring and Ring, on the same
pairs.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any

from .method_comparison_config import ComparisonConfig


def _train_config(config: ComparisonConfig, episodes: int):
    from agents.sb3_train import TrainConfig

    n_envs = 1 if config.workers == 0 else config.workers  # None: one env per CPU (TrainConfig's default)
    return TrainConfig(algo="ppo", task=config.task, preset=config.preset, scenario=config.scenario,
                       total_timesteps=episodes, n_envs=n_envs, seed=config.seed,
                       out=str(config.out_dir / "ppo"), cache_dir=config.cache_dir,
                       n_steps=config.ppo_n_steps, batch_size=16,
                       env_kwargs={"bed_seeds": list(config.bed_seeds)}, progress=config.progress)


def curve_targets(config: ComparisonConfig) -> list[int]:
    """The training lengths (episodes) the policy is evaluated at: every ``curve_every``, and the end."""
    k = config.curve_every or config.ppo_n_steps * _train_config(config, config.episodes).envs
    n = config.episodes
    return sorted({*range(k, n + 1, k), n})


def learning_curve(config: ComparisonConfig, evaluator) -> list[dict[str, Any]]:
    """Train PPO in stages and evaluate its deterministic policy on the held-out pairs after each.

    Stage T trains the run to T episodes (:func:`agents.sb3_train.train` resumes from its checkpoint),
    keeps the model as ``ppo/snapshots/ppo-<T>.zip`` (with ``.json``: the episodes it actually trained,
    PPO rounds up to whole rollouts, and the training's wall time) and runs, for every held-out bed s,
    the design of the policy's action for bed s's observation on bed s (candidate ``ppo-e<T>-s<s>``,
    stored in ``evaluator``'s results file). A rerun reuses the snapshots and the stored rows.

    Returns:
        One dict per stage: ``target``, ``episodes``, ``train_wall_s``, ``losses`` (bed -> loss) and
        ``designs`` (bed -> description).
    """
    import shutil

    import numpy as np

    from agents.sb3_train import load_model, policy_action, train
    from agents.scoring import Candidate
    from agents.search import design_from_action

    tcfg = _train_config(config, config.episodes)
    snaps = tcfg.out_dir / "snapshots"
    points = []
    for target in curve_targets(config):
        snap = snaps / f"ppo-{target:06d}.zip"
        meta_path = snap.with_suffix(".json")
        if snap.exists() and meta_path.exists():
            model = load_model(snap, "ppo")
            meta = json.loads(meta_path.read_text())
        else:
            t0 = time.perf_counter()
            model = train(dataclasses.replace(tcfg, total_timesteps=target))
            snaps.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(tcfg.out_dir / "model.zip", snap)
            meta = {"target": target, "episodes": int(model.num_timesteps),
                    "train_wall_s": time.perf_counter() - t0}
            meta_path.write_text(json.dumps(meta, indent=1))
        cands = []
        for s in config.held_out:
            action = policy_action(model, tcfg, seed=s)
            design = design_from_action(action, config.preset, config.task)
            cands.append(Candidate(f"ppo-e{target:06d}-s{s}", design, np.asarray(action, float),
                                   "ppo-policy"))
        losses, designs = {}, {}
        for s, cand in zip(config.held_out, cands, strict=True):
            (score,) = evaluator.evaluate([cand], seeds=(s,))
            losses[s] = score.loss
            designs[s] = cand.design.describe()
        points.append({**meta, "losses": losses, "designs": designs})
    return points


def learning_curve_rows(points: list[dict[str, Any]], lines: dict[str, Any]) -> list[dict[str, Any]]:
    """The learning curve's table: held-out loss [95 % CI] per stage, paired differences to each line."""
    from agents.report import bed_losses
    from agents.stats import fmt_interval, interval, paired_difference, verdict

    rows = []
    refs = {name: bed_losses(score) for name, score in lines.items() if score is not None}
    for p in points:
        losses = {int(k): v for k, v in p["losses"].items()}
        m, lo, hi = interval(losses.values())
        row = {"episodes": p["episodes"], "loss_mean": m, "loss_lo": lo, "loss_hi": hi,
               "held_out": fmt_interval(m, lo, hi),
               "distinct_designs": len(set(p["designs"].values()))}
        for name, ref in refs.items():
            d, dlo, dhi, _ = paired_difference(losses, ref)
            row[f"vs_{name}"], row[f"vs_{name}_lo"], row[f"vs_{name}_hi"] = d, dlo, dhi
            row[f"vs_{name}_verdict"] = verdict(dlo, dhi)
            row[f"vs_{name}_text"] = f"{fmt_interval(d, dlo, dhi)} {verdict(dlo, dhi)}"
        rows.append(row)
    return rows


def plot_learning_curve(rows: list[dict[str, Any]], lines: dict[str, Any], path: Path, title: str) -> Path:
    """``learning_curve.png``: held-out loss (mean, 95 % band) vs training episodes, with lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from agents.report import bed_losses
    from agents.stats import interval

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    x = np.array([r["episodes"] for r in rows], float)
    m = np.array([r["loss_mean"] for r in rows], float)
    lo = np.array([r["loss_lo"] for r in rows], float)
    hi = np.array([r["loss_hi"] for r in rows], float)
    ax.plot(x, m, "o-", color="C0", label="PPO policy (deterministic)")
    ok = np.isfinite(lo) & np.isfinite(hi)
    if ok.any():
        ax.fill_between(x[ok], lo[ok], hi[ok], color="C0", alpha=0.25, label="95 % interval")
    styles = {"cma": ("C1", "CMA-ES best single design"), "no_ring": ("C2", "No-ring"),
              "ring": ("C3", "Ring")}
    for name, score in lines.items():
        if score is None:
            continue
        mean = interval(bed_losses(score).values())[0]
        color, label = styles.get(name, ("k", name))
        ax.axhline(mean, color=color, ls="--", lw=1.2, label=f"{label} ({mean:.3g})")
    ax.set_xlabel("training episodes (simulations)")
    ax.set_ylabel("held-out loss, -reward (lower is better)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def learning_curve_table(rows: list[dict[str, Any]], matched_row: dict[str, Any] | None,
                         config: ComparisonConfig) -> str:
    """The learning curve's markdown table, and a line on the matched CMA-ES pick when it has one."""
    from agents.report import markdown_table

    n = len(config.held_out)
    table = markdown_table(rows, ["episodes", "held_out", "distinct_designs", "vs_cma_text",
                                  "vs_no_ring_text", "vs_ring_text"],
                           ["episodes", f"held-out loss [95 % CI] ({n} pairs)", "distinct designs",
                            "PPO - CMA-ES [95 % CI, paired]", "PPO - No-ring", "PPO - Ring"])
    if matched_row is not None and "held_out" in matched_row:
        table += (f"\n\nCMA-ES ({matched_row['method']}, {matched_row['search_sims']} simulations): "
                  f"{matched_row.get('design', '')}, held-out loss {matched_row['held_out']}.")
    return table

