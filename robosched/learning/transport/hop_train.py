"""Training of the hop policy (method ``hopnet``): imitation of the best demonstration,
then self-labelling.

Why this recipe, on two CPU cores:

1. **Warm start by imitation of the best demonstration.** Every training instance is
   dispatched by each shipped rule (FIFO, MWKR, MOR, SPT, LWKR, FDD/MWKR; active and
   non-delay schemes) through the same decision points the policy sees, and every job
   shop is also scheduled by CP-SAT and replayed (:mod:`.hop_experts`, ``expert_time``
   seconds per operation); the best of these demonstrations is the instance's first
   elite, and its choices are the labels (cross-entropy over the candidates). On the job
   shops CP-SAT's schedules are 10-15% better than the best rule's, in a few seconds each;
   the cells learn from the rules.
2. **Self-labelling** (Corsini et al., the Self-Labeling job-shop scheduler): each round,
   the current policy samples ``samples`` schedules per instance; the best of them, and
   of the best schedule the instance ever had (an elite kept across rounds, seeded with
   the best rule's), is imitated. No expert solver is needed, so the same loop trains on
   classic job shops, IFAC-type cells with buffers, blocking and zones, Bilge-Ulusoy AGV
   cells and large robot cells alike: one checkpoint for every transport instance.

Deep Q-learning (the paper's method, method ``dqn``) was not kept for this network: its
per-action Q needs a value scale shared by instances whose makespans differ by 100x, and
the rewards of a 2000-step Taillard episode are too delayed for the 2-core budget, while
self-labelling needs only the makespan. The training mix (:func:`training_mix`) is drawn
from the generators, never from the benchmark sets (Taillard, the fixed IFAC cell,
Bilge-Ulusoy's 40 instances), so those stay held out. Validation after every round: the
greedy policy's mean makespan over the best rule's on fixed validation instances; the
best round is the checkpoint. Deterministic per seed (one torch thread).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from robosched.learning.transport.hop_experts import SECONDS_PER_OPERATION, expert_episode
from robosched.learning.transport.hop_mix import DEFAULT_MIX
from robosched.learning.transport.hop_network import HopNet, save
from robosched.learning.transport.hop_rollout import Episode, greedy_chooser, play, rule_chooser, sampling_chooser
from robosched.problems import TransportProblem
from robosched.problems.transport import Job, Operation, Station


@dataclass
class HopSettings:
    instances: int = 240
    val_instances: int = 6  # per family of the mix
    rounds: int = 5
    samples: int = 16
    imitation_epochs: int = 8
    epochs: int = 3  # per self-labelling round
    lr: float = 5e-4
    batch_size: int = 128
    hidden: int = 64
    blocks: int = 2
    heads: int = 4
    seed: int = 0
    init: str | None = None  # a hopnet checkpoint to continue from (its network sizes win)
    expert_time: float = SECONDS_PER_OPERATION  # CP-SAT's seconds per operation of a job shop (0: no CP-SAT)
    mix: tuple[tuple[str, float], ...] = DEFAULT_MIX
    extra: dict[str, Any] = field(default_factory=dict)


def random_jobshop(n_jobs: int, n_machines: int, rng: np.random.Generator, name: str) -> TransportProblem:
    """A job shop in Taillard's manner: every job visits every machine once in a random
    order, processing ~ U{1..99}."""
    machines = [f"M{i}" for i in range(n_machines)]
    jobs = tuple(
        Job(f"J{j + 1}", tuple(Operation((machines[int(m)],), int(rng.integers(1, 100)))
                               for m in rng.permutation(n_machines)))
        for j in range(n_jobs)
    )
    return TransportProblem(stations=tuple(Station(m, "machine") for m in machines), jobs=jobs, name=name)


def draw(family: str, rng: np.random.Generator, name: str) -> TransportProblem:
    if family.startswith("jobshop-"):
        n, m = (int(v) for v in family.removeprefix("jobshop-").split("x"))
        return random_jobshop(n, m, rng, name)
    from robosched.generators.transport import generate_one

    return generate_one(family, rng, name)


def available(mix: tuple[tuple[str, float], ...]) -> tuple[tuple[str, float], ...]:
    """The mix without presets this robosched does not have (renormalised)."""
    from robosched.generators.transport import presets

    have = presets()
    kept = tuple((f, w) for f, w in mix if f.startswith("jobshop-") or f in have)
    total = sum(w for _, w in kept)
    return tuple((f, w / total) for f, w in kept)


def training_mix(
    count: int, seed: int, mix: tuple[tuple[str, float], ...]
) -> list[tuple[str, TransportProblem]]:
    """``count`` (family, instance) pairs, families in proportion to ``mix``."""
    from robosched.generators import rng_for

    mix = available(mix)
    out: list[tuple[str, TransportProblem]] = []
    for k, (family, share) in enumerate(mix):
        n = max(1, round(share * count))
        for i in range(n):
            out.append((family, draw(family, rng_for(seed + 1000 * k, i), f"{family}-{seed}-{i:04d}")))
    return out


def rule_choosers() -> dict[str, Callable]:
    from robosched.heuristics.fifo import first_in
    from robosched.heuristics.transport_priority import RULES

    rules = {"fifo": first_in, **RULES}
    return {f"{name}/{scheme}": rule_chooser(rule, scheme) for name, rule in rules.items()
            for scheme in ("active", "non-delay")}


def best_rule(problem: TransportProblem, record: bool = True) -> tuple[str, Episode]:
    """The best shipped rule's episode on ``problem`` (name ``rule/scheme``)."""
    best: tuple[str, Episode] | None = None
    for name, choose in rule_choosers().items():
        ep = play(problem, choose, record=record)
        if ep.makespan is not None and (best is None or ep.makespan < best[1].makespan):  # type: ignore[operator]
            best = (name, ep)
    assert best is not None, f"no rule schedules {problem.name}"
    return best


def _batches(episodes: list[Episode], batch_size: int, rng: np.random.Generator):
    rows = [(x, c) for ep in episodes for x, c in zip(ep.states, ep.choices, strict=True)]
    order = rng.permutation(len(rows))
    for i in range(0, len(order), batch_size):
        chunk = [rows[j] for j in order[i:i + batch_size]]
        width = max(x.shape[0] for x, _ in chunk)
        feats = np.zeros((len(chunk), width, chunk[0][0].shape[1]), dtype=np.float32)
        pad = np.ones((len(chunk), width), dtype=bool)
        for b, (x, _) in enumerate(chunk):
            feats[b, : x.shape[0]] = x
            pad[b, : x.shape[0]] = False
        yield torch.from_numpy(feats), torch.from_numpy(pad), torch.tensor([c for _, c in chunk])


def fit(net: HopNet, opt: torch.optim.Optimizer, episodes: list[Episode], epochs: int, batch_size: int,
        rng: np.random.Generator) -> float:
    """Cross-entropy of the scores against the episodes' choices; the last epoch's mean loss."""
    net.train()
    mean = 0.0
    for _ in range(epochs):
        total, n = 0.0, 0
        for x, pad, y in _batches(episodes, batch_size, rng):
            loss = F.cross_entropy(net(x, pad), y)
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
            opt.step()
            total += loss.item() * len(y)
            n += len(y)
        mean = total / max(1, n)
    net.eval()
    return mean


def evaluate(net: HopNet, val: list[tuple[str, TransportProblem, int]]) -> dict[str, Any]:
    """Greedy makespan over the best rule's, mean per family and overall (lower is better)."""
    by: dict[str, list[float]] = {}
    choose = greedy_chooser(net)
    for family, p, rule_ms in val:
        ep = play(p, choose)
        ratio = ep.makespan / rule_ms if ep.makespan is not None else 2.0
        by.setdefault(family, []).append(ratio)
    fam = {f: float(np.mean(v)) for f, v in by.items()}
    return {"val_ratio": float(np.mean(list(fam.values()))), "val_by_family": fam}


def train(
    s: HopSettings, out: str | Path, progress: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Train, write the best round's checkpoint to ``out``; the history."""
    from robosched.learning.imitation import seed_everything

    say = progress or (lambda _m: None)
    rng = seed_everything(s.seed)
    t0 = time.perf_counter()
    train_set = training_mix(s.instances, s.seed, s.mix)
    val_set = [(f, p, best_rule(p, record=False)[1].makespan)
               for f, p in training_mix(s.val_instances * len(available(s.mix)), s.seed + 7919, s.mix)]
    say(f"{len(train_set)} training and {len(val_set)} validation instances "
        f"({', '.join(f for f, _ in available(s.mix))})")
    elite: list[Episode] = []
    by_expert = 0
    for n, (_, p) in enumerate(train_set):
        demo = best_rule(p)[1]
        expert = expert_episode(p, s.expert_time, s.seed)  # None for a cell
        if expert is not None and expert.makespan < demo.makespan:  # type: ignore[operator]
            demo = expert
            by_expert += 1
        elite.append(demo)
        if (n + 1) % 50 == 0 or n + 1 == len(train_set):
            say(f"demonstrations: {n + 1}/{len(train_set)}, {by_expert} by CP-SAT "
                f"({time.perf_counter() - t0:.0f} s)")
    if s.init is not None:
        from robosched.learning.transport.hop_network import load_checkpoint, model_from_checkpoint

        net = model_from_checkpoint(load_checkpoint(s.init))
        s.hidden, s.blocks, s.heads = net.hidden, net.blocks, net.heads
    else:
        net = HopNet(s.hidden, s.blocks, s.heads)
    opt = torch.optim.Adam(net.parameters(), lr=s.lr)
    history: list[dict[str, Any]] = []
    best: dict[str, Any] | None = None

    def checkpoint(row: dict[str, Any]) -> None:
        nonlocal best
        history.append(row)
        say(f"{row['phase']}: loss {row['loss']:.3f}, validation {row['val_ratio']:.4f} x best rule "
            f"({', '.join(f'{k} {v:.3f}' for k, v in row['val_by_family'].items())}), "
            f"elite {row['elite_ratio']:.4f} x first demonstration, {row['time_s']:.0f} s")
        if best is None or row["val_ratio"] < best["val_ratio"]:
            best = row
            save(out, net, {**asdict(s), "mix": [list(m) for m in s.mix]}, history)

    first_ms = [ep.makespan for ep in elite]
    loss = fit(net, opt, elite, s.imitation_epochs, s.batch_size, rng)
    checkpoint({"phase": "imitation", "loss": loss, **evaluate(net, val_set), "elite_ratio": 1.0, "by_cpsat": by_expert,
                "time_s": time.perf_counter() - t0})
    for r in range(s.rounds):
        improved = 0
        for i, (_, p) in enumerate(train_set):
            choose = sampling_chooser(net, rng)
            for _ in range(s.samples):
                ep = play(p, choose, record=True)
                if ep.makespan is not None and ep.makespan < elite[i].makespan:  # type: ignore[operator]
                    elite[i] = ep
                    improved += 1
        loss = fit(net, opt, elite, s.epochs, s.batch_size, rng)
        ratio = float(np.mean([e.makespan / m for e, m in zip(elite, first_ms, strict=True)]))  # type: ignore[operator]
        checkpoint({"phase": f"round{r + 1}", "loss": loss, **evaluate(net, val_set), "elite_ratio": ratio,
                    "improved": improved, "time_s": time.perf_counter() - t0})
    if best is not None:
        from robosched.learning.checkpoint_io import keep_best
        from robosched.learning.transport.hop_network import FORMAT

        keep_best(out, FORMAT, "transport hopnet", net, history)
    return history


__all__ = ["DEFAULT_MIX", "HopSettings", "best_rule", "draw", "random_jobshop", "train", "training_mix"]
