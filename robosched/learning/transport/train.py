"""Training: imitation of a rule-rollout expert, DAgger, then Double DQN with demonstrations.

Why this order: the paper needed millions of steps from scratch; on 2 CPU cores that is
out of reach. The dispatcher's rules already give good legal trajectories, and a
one-step lookahead over them (:func:`pilot_values`: try every legal action, wait
included, complete the schedule with each of four rules, keep the best) is a much stronger and
state-consistent expert (ifac-fixed: 463 against the best rule's 512). So:

1. **Demonstrations** (``expert="pilot"``; ``"rules"``: the best single rule's episode per
   instance): every training instance played by the expert through the env; its
   transitions, rewards included, also stay in the replay memory as demonstrations.
2. **Imitation pre-training**: cross-entropy of the masked Q-values against the
   expert's action, plus (``value_weight`` > 0, the shipped checkpoint: 1) the MSE of
   every legal action's Q against how much worse its pilot completion is than the best
   one (:func:`value_target`), since the pilot computes those anyway: 581.5 against
   583.4 on 50 unseen IFAC cells, trained alike.
3. **DAgger** (``dagger_rounds``): the greedy network drives, the pilot labels the states
   it reaches, the network is retrained on all labels, so it learns to recover from its
   own mistakes.
4. **Deep Q-learning** (Algorithm 1 of the paper, with the issue's extras): ε-greedy
   over the legal actions (the paper's reduced action space), replay memory (own
   transitions plus the demonstrations), Adam, Huber loss on Double-DQN targets, target
   net synchronised every ``tau`` steps (the paper's τ = 50, γ = 0.99), and DQfD's
   large-margin loss on demonstration samples so the TD phase does not forget the expert.

Validation after imitation, each DAgger round and every ``val_every`` episodes: the
greedy policy on fixed validation instances (share solved, mean makespan); the best
validation is the checkpoint. Deterministic per seed: one torch thread, seeded torch /
numpy, seeded instance generation.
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

from robosched.learning.transport.actions import wait_action
from robosched.learning.transport.env import TransportEnv
from robosched.learning.transport.network import QNet, masked, save
from robosched.learning.transport.rollout import Transition, greedy, rule_episode
from robosched.learning.transport.state import MAX_JOBS, N_ACTIONS
from robosched.problems import TransportProblem


@dataclass
class DqnSettings:
    episodes: int = 300
    imitation_epochs: int = 30
    lr: float = 1e-3
    dqn_lr: float = 2e-4
    batch_size: int = 64
    gamma: float = 0.99
    tau: int = 50
    eps_start: float = 0.2
    eps_end: float = 0.02
    margin: float = 0.8
    value_weight: float = 1.0  # > 0: also regress Q on the pilot's per-action completions (see _imitate)
    demo_weight: float = 1.0
    memory: int = 20000
    hidden: int = 128
    layers: int = 2
    arch: str = "shared"
    val_every: int = 25
    expert: str = "pilot"  # "pilot" (rollout expert, see pilot_action) or "rules" (best rule per instance)
    dagger_rounds: int = 2
    dagger_instances: int = 150
    dagger_epochs: int = 15
    seed: int = 0
    extra: dict[str, Any] = field(default_factory=dict)


def rules() -> dict[str, Callable]:
    from robosched.heuristics.fifo import first_in
    from robosched.heuristics.transport_priority import RULES

    return {"fifo": first_in, **RULES}


def demonstrations(problems: list[TransportProblem]) -> tuple[list[Transition], list[dict[str, Any]]]:
    """The best rule's trajectory per instance, and which rule / makespan that was."""
    demos: list[Transition] = []
    info: list[dict[str, Any]] = []
    env = TransportEnv(problems[0])
    for p in problems:
        best: tuple[int, str, list[Transition]] | None = None
        for name, rule in rules().items():
            trans, ms = rule_episode(env, rule, p)
            if best is None or ms < best[0]:
                best = (ms, name, trans)
        assert best is not None
        demos += best[2]
        info.append({"instance": p.name, "rule": best[1], "makespan": best[0]})
    return demos, info


def _complete(core: Any, st: Any, rule: Callable) -> int:
    """The makespan (last operation or move end) of ``rule`` completing state ``st`` in place."""
    limit = core.step_limit()
    while not core.done(st) and limit > 0:
        limit -= 1
        conflict = core.legal_hops(st)
        if not conflict:
            return 1 << 30
        core.apply(st, min(conflict, key=lambda h: (*rule(h), h.start, h.job_index, h.robot or "")))
    if not core.done(st):
        return 1 << 30
    return max([*(r.end for r in st.runs), *(m.end for m in st.moves)], default=0)


COMPLETION = ("mor", "fdd_mwkr", "mwkr", "fifo")


def pilot_values(env: TransportEnv, completion: tuple[str, ...] = COMPLETION) -> dict[int, int]:
    """The pilot expert's view of ``env``'s current state: for every legal action (wait
    included), the best makespan of completing the schedule after it with each
    ``completion`` rule. A stronger, state-consistent expert than "the best rule" (a
    rollout method: never worse than the best of those rules, whose own choices are
    candidates)."""
    import copy

    table = rules()
    values: dict[int, int] = {}
    candidates: list[tuple[int, Any]] = sorted(env.table.items())
    if env.can_wait:
        candidates.append((wait_action(MAX_JOBS), None))
    for a, hop in candidates:
        for name in completion:
            st = copy.deepcopy(env.state)
            if hop is None:
                env.core.wait(st)
            else:
                env.core.apply(st, hop)
            ms = _complete(env.core, st, table[name])
            values[a] = min(values.get(a, ms), ms)
    assert values
    return values


def pilot_action(env: TransportEnv, completion: tuple[str, ...] = COMPLETION) -> int:
    """The pilot expert's action: the legal action of the best completion (ties: the
    lowest action index, i.e. job order, machine before buffer, wait last)."""
    values = pilot_values(env, completion)
    return min(values, key=lambda a: (values[a], a))


def value_target(values: dict[int, int], scale: float) -> np.ndarray:
    """The regression target of one labelled state: per legal action, how much worse its
    best completion is than the best action's, in units of ``scale`` (the instance's
    longest operation), negated (0 for the best action); NaN for illegal actions."""
    out = np.full(N_ACTIONS, np.nan, dtype=np.float32)
    best = min(values.values())
    for a, ms in values.items():
        out[a] = -(ms - best) / scale
    return out


def labelled_episodes(
    problems: list[TransportProblem], net: QNet | None = None, progress: Callable[[str], None] | None = None,
) -> tuple[list[Transition], list[dict[str, Any]], list[np.ndarray]]:
    """Episodes labelled by the pilot (:func:`pilot_values`): the transitions (with the
    pilot's action as the action), per instance its makespan, and per state the value
    target (:func:`value_target`). ``net=None``: the pilot drives (demonstrations);
    otherwise the greedy ``net`` drives and the pilot only labels the states it reaches
    (DAgger), so the network learns to recover from its own mistakes."""
    demos: list[Transition] = []
    info: list[dict[str, Any]] = []
    targets: list[np.ndarray] = []
    env = TransportEnv(problems[0])
    for n, p in enumerate(problems):
        obs, inf = env.reset(options={"problem": p})
        scale = float(max(op.processing for j in p.jobs for op in j.operations))
        while True:
            values = pilot_values(env)
            label = min(values, key=lambda a: (values[a], a))
            targets.append(value_target(values, scale))
            act = label
            if net is not None:
                with torch.no_grad():
                    act = int(torch.argmax(masked(net(torch.from_numpy(obs)), torch.from_numpy(inf["action_mask"]))))
            nobs, r, term, trunc, ninf = env.step(act)
            demos.append((obs, inf["action_mask"], label, r, nobs, ninf["action_mask"], term))
            obs, inf = nobs, ninf
            if term or trunc:
                break
        info.append({"instance": p.name, "rule": "pilot" if net is None else "dagger", "makespan": env.makespan()})
        if progress and (n + 1) % 50 == 0:
            progress(f"{'pilot' if net is None else 'DAgger'} labels: {n + 1}/{len(problems)} instances")
    return demos, info, targets


def evaluate(net: QNet, problems: list[TransportProblem]) -> dict[str, float]:
    """Greedy rollouts: share solved, mean makespan and mean makespan / lower bound (over
    the solved). The checkpoint is chosen on the ratio, so that a validation set mixing
    cell shapes (IFAC makespans ~550, Bilge-Ulusoy ~130) weighs each instance alike."""
    from robosched.heuristics.transport_dispatch import lower_bound

    ms = [(greedy(net, p)[1], max(1, lower_bound(p))) for p in problems]
    ok = [(m, lb) for m, lb in ms if m is not None]
    return {
        "val_solved": len(ok) / len(ms),
        "val_makespan": float(np.mean([m for m, _ in ok])) if ok else float("nan"),
        "val_ratio": float(np.mean([m / lb for m, lb in ok])) if ok else float("nan"),
    }


def _imitate(
    net: QNet, opt: torch.optim.Optimizer, demos: list[Transition], epochs: int, batch_size: int,
    rng: np.random.Generator, say: Callable[[str], None], targets: list[np.ndarray] | None = None,
    value_weight: float = 0.0,
) -> float:
    """Cross-entropy of the masked Q-values against the labelled actions, plus
    ``value_weight`` times the MSE of the legal actions' Q-values against the pilot's
    value targets (every action's completion, not only the best one's: far more signal
    per state than the label); the last epoch's loss."""
    obs_all, mask_all, a_all = (_batch(demos)[i] for i in (0, 1, 2))
    use_values = value_weight > 0 and targets is not None
    if use_values:
        tgt_all = torch.from_numpy(np.stack(targets))
    total = 0.0
    for epoch in range(epochs):
        order = torch.from_numpy(rng.permutation(len(demos)))
        total = 0.0
        for i in range(0, len(order), batch_size):
            idx = order[i:i + batch_size]
            q = net(obs_all[idx])
            loss = F.cross_entropy(masked(q, mask_all[idx]), a_all[idx])
            if use_values:
                tgt = tgt_all[idx]
                legal = ~torch.isnan(tgt)
                loss = loss + value_weight * F.mse_loss(q[legal], tgt[legal])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        if epoch == epochs - 1 or (epoch + 1) % 10 == 0:
            say(f"imitation epoch {epoch + 1}/{epochs}: loss {total / len(demos):.4f}")
    return total / max(1, len(demos))


def _batch(rows: list[Transition]) -> tuple[torch.Tensor, ...]:
    obs, mask, a, r, nobs, nmask, done = zip(*rows)
    return (
        torch.from_numpy(np.stack(obs)), torch.from_numpy(np.stack(mask)), torch.tensor(a),
        torch.tensor(r, dtype=torch.float32), torch.from_numpy(np.stack(nobs)), torch.from_numpy(np.stack(nmask)),
        torch.tensor(done, dtype=torch.float32),
    )


def _better(row: dict[str, float], best: dict[str, float] | None) -> bool:
    if best is None:
        return True
    return (row["val_solved"], -row["val_ratio"]) > (best["val_solved"], -best["val_ratio"])


def train(
    train_set: list[TransportProblem],
    val_set: list[TransportProblem],
    out: str | Path,
    s: DqnSettings,
    progress: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Train, write the best checkpoint to ``out`` and its curve to ``out.png``; the history."""
    from robosched.learning.imitation import seed_everything

    say = progress or (lambda _m: None)
    rng = seed_everything(s.seed)
    t0 = time.perf_counter()
    net = QNet(s.hidden, s.layers, s.arch)
    targets: list[np.ndarray] | None = None
    if s.expert == "pilot":
        demos, demo_info, targets = labelled_episodes(train_set, progress=say)
    else:
        demos, demo_info = demonstrations(train_set)
    s.extra["demo_rules"] = {r: sum(d["rule"] == r for d in demo_info) for r in ("pilot", *rules())}
    s.extra["demo_makespan"] = float(np.mean([d["makespan"] for d in demo_info]))
    say(f"{len(demos)} demonstration steps from {len(train_set)} instances ({time.perf_counter() - t0:.1f} s)")

    # ---- imitation
    opt = torch.optim.Adam(net.parameters(), lr=s.lr)
    history: list[dict[str, Any]] = []
    best: dict[str, Any] | None = None
    best_state: dict[str, torch.Tensor] = {}

    def checkpoint(row: dict[str, Any]) -> None:
        nonlocal best, best_state
        history.append(row)
        if _better(row, best):
            best = row
            best_state = {k: v.detach().clone() for k, v in net.state_dict().items()}

    total = _imitate(net, opt, demos, s.imitation_epochs, s.batch_size, rng, say, targets, s.value_weight)
    row = {"episode": 0, "phase": "imitation", "loss": total, **evaluate(net, val_set), "time_s": time.perf_counter() - t0}
    checkpoint(row)
    say(f"after imitation: validation solved {row['val_solved']:.2f}, makespan {row['val_makespan']:.1f}, "
        f"vs bound {row['val_ratio']:.4f}")
    labelled = list(demos)  # DAgger labels feed imitation only (their rewards are the policy's, not the label's)
    labelled_targets = list(targets) if targets is not None else None
    for k in range(s.dagger_rounds):
        chosen = [train_set[int(i)] for i in rng.choice(len(train_set), min(s.dagger_instances, len(train_set)),
                                                         replace=False)]
        more, _, more_targets = labelled_episodes(chosen, net)
        labelled += more
        if labelled_targets is not None:
            labelled_targets += more_targets
        total = _imitate(net, opt, labelled, s.dagger_epochs, s.batch_size, rng, say, labelled_targets, s.value_weight)
        row = {"episode": 0, "phase": f"dagger{k + 1}", "loss": total, **evaluate(net, val_set),
               "time_s": time.perf_counter() - t0}
        checkpoint(row)
        say(f"DAgger round {k + 1}/{s.dagger_rounds}: {len(labelled)} labelled states, validation solved "
            f"{row['val_solved']:.2f}, makespan {row['val_makespan']:.1f}, vs bound {row['val_ratio']:.4f} "
            f"({row['time_s']:.0f} s)")
    net.load_state_dict(best_state)  # Q-learning starts from the best imitation network

    # ---- Double DQN with demonstrations
    target = QNet(s.hidden, s.layers, s.arch)
    target.load_state_dict(net.state_dict())
    opt = torch.optim.Adam(net.parameters(), lr=s.dqn_lr)
    memory: list[Transition] = []
    env = TransportEnv(train_set[0])
    steps = 0
    for ep in range(1, s.episodes + 1):
        eps = s.eps_start + (s.eps_end - s.eps_start) * min(1.0, ep / max(1, s.episodes))
        p = train_set[int(rng.integers(len(train_set)))]
        obs, info = env.reset(options={"problem": p})
        losses: list[float] = []
        while True:
            mask = info["action_mask"]
            legal = np.flatnonzero(mask)
            if rng.random() < eps:
                a = int(rng.choice(legal))
            else:
                with torch.no_grad():
                    a = int(torch.argmax(masked(net(torch.from_numpy(obs)), torch.from_numpy(mask))))
            nobs, r, term, trunc, ninfo = env.step(a)
            memory.append((obs, mask, a, r, nobs, ninfo["action_mask"], term))
            if len(memory) > s.memory:
                memory.pop(0)
            obs, info = nobs, ninfo
            steps += 1
            losses.append(_learn(net, target, opt, memory, demos, rng, s))
            if steps % s.tau == 0:
                target.load_state_dict(net.state_dict())
            if term or trunc:
                break
        row = {"episode": ep, "phase": "dqn", "loss": float(np.mean(losses)), "epsilon": eps,
               "train_makespan": env.makespan() if env.solved() else None, "train_solved": env.solved()}
        if ep % s.val_every == 0 or ep == s.episodes:
            row.update(evaluate(net, val_set), time_s=time.perf_counter() - t0)
            say(f"episode {ep}/{s.episodes}: validation solved {row['val_solved']:.2f}, "
                f"makespan {row['val_makespan']:.1f} ({row['time_s']:.0f} s)")
            checkpoint(row)
        else:
            history.append(row)
    assert best is not None
    net.load_state_dict(best_state)
    s.extra.update(best_episode=best["episode"], best_val_makespan=best["val_makespan"],
                   best_val_solved=best["val_solved"], best_val_ratio=best["val_ratio"], train_s=round(time.perf_counter() - t0, 1))
    settings = {k: v for k, v in asdict(s).items() if k != "extra"} | {"extra": s.extra}
    save(out, net, settings, history)
    write_curve(Path(out).with_suffix(".png"), history)
    return history


def _learn(
    net: QNet, target: QNet, opt: torch.optim.Optimizer, memory: list[Transition], demos: list[Transition],
    rng: np.random.Generator, s: DqnSettings,
) -> float:
    """One Double-DQN step on own + demonstration samples, with DQfD's margin loss on the latter."""
    half = s.batch_size // 2
    if len(memory) < half:
        return float("nan")
    own = [memory[i] for i in rng.integers(len(memory), size=half)]
    demo = [demos[i] for i in rng.integers(len(demos), size=half)]
    obs, mask, a, r, nobs, nmask, done = _batch(own + demo)
    q = net(obs)
    qa = q.gather(1, a[:, None]).squeeze(1)
    with torch.no_grad():
        legal_next = nmask.sum(1) > 0
        na = torch.argmax(masked(net(nobs), nmask), 1)  # Double DQN: online net picks, target evaluates
        nq = target(nobs).gather(1, na[:, None]).squeeze(1)
        nq = torch.where(legal_next, nq, torch.zeros_like(nq))
        y = r + s.gamma * (1.0 - done) * nq
    td = F.smooth_l1_loss(qa, y)
    # large margin (DQfD): the demonstrated action's Q must beat every other legal action by `margin`
    qd, md, ad = q[half:], mask[half:], a[half:]
    margins = torch.full_like(qd, s.margin).scatter(1, ad[:, None], 0.0)
    best = masked(qd + margins, md).max(1).values
    demo_loss = (best - qd.gather(1, ad[:, None]).squeeze(1)).mean()
    loss = td + s.demo_weight * demo_loss
    opt.zero_grad()
    loss.backward()
    torch.nn.utils.clip_grad_norm_(net.parameters(), 10.0)
    opt.step()
    return loss.item()


def write_curve(path: str | Path, history: list[dict[str, Any]]) -> None:
    """The paper's Fig. 2 / Fig. 6: makespan per episode (training episodes and greedy
    validation) and the share of validation instances solved."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
    tr = [(h["episode"], h["train_makespan"]) for h in history if h.get("train_makespan") is not None]
    val = [h for h in history if "val_makespan" in h]
    if tr:
        axes[0].plot(*zip(*tr), ".", alpha=0.4, label="training episode (ε-greedy)")
    axes[0].plot([h["episode"] for h in val], [h["val_makespan"] for h in val], "o-", label="validation (greedy)")
    axes[0].set_xlabel("episode")
    axes[0].set_ylabel("makespan")
    axes[0].legend()
    axes[1].plot([h["episode"] for h in val], [h["val_solved"] for h in val], "s-")
    axes[1].set_ylim(-0.05, 1.05)
    axes[1].set_xlabel("episode")
    axes[1].set_ylabel("share solved")
    axes[1].set_title("share of validation instances solved")
    from matplotlib.ticker import MaxNLocator

    for ax in axes:  # episodes are whole numbers
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    fig.tight_layout()
    from robosched.io import save_figure

    save_figure(fig, path, dpi=90)
    plt.close(fig)
