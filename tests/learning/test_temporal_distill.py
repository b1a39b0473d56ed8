"""The distilled temporal policy: its loss, its training loop, the shipped ``fast`` checkpoint."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from robosched.generators import generate
from robosched.learning.temporal import distill, policy
from robosched.learning.temporal.network import FastScorer, RoboGNN, collate
from robosched.learning.temporal.state import ScheduleState
from robosched.learning.temporal.train import load_checkpoint
from robosched.result import Status
from robosched.solve import solve
from robosched.validate import validate


def test_loss_is_the_teachers_entropy_at_the_teachers_values_and_falls_towards_them() -> None:
    s = distill.DistillSettings()
    target = torch.tensor([-3.0, -1.0, -2.0, -5.0, -4.0])
    counts = [3, 2]
    loss, ce, mse = distill.distill_loss(target.clone(), counts, target, s)
    assert float(loss) == pytest.approx(ce)  # mse is 0
    entropy = 0.0
    for part in (target[:3], target[3:]):
        p = torch.softmax(part, 0)
        entropy -= float((p * torch.log(p)).sum())
    assert mse == 0.0 and ce == pytest.approx(entropy / 2, rel=1e-6)
    # one gradient step from a wrong ranking lowers the loss
    q = torch.tensor([-1.0, -3.0, -2.0, -4.0, -5.0], requires_grad=True)
    before, _, _ = distill.distill_loss(q, counts, target, s)
    before.backward()
    with torch.no_grad():
        after, _, _ = distill.distill_loss(q - 0.1 * q.grad, counts, target, s)
    assert float(after) < float(before.detach())


def test_visit_labels_every_state_with_a_choice_by_the_teacher() -> None:
    torch.manual_seed(1)
    teacher, ranker = RoboGNN(hidden=16, heads=2).eval(), RoboGNN(hidden=8, heads=2).eval()
    t_scorer, r_scorer = FastScorer(teacher), FastScorer(ranker)
    problem = generate("temporal", "small-r2", 1, seed=5)[0]
    with torch.inference_mode():
        states = distill.visit(problem, r_scorer, t_scorer, np.random.default_rng(0), 0.0)
        assert states and all(len(x.graph.pairs) > 1 for x in states)
        for x in states[:3]:
            np.testing.assert_allclose(x.q, teacher(collate([x.graph])).numpy(), rtol=1e-4, atol=1e-4)


def test_distillation_writes_a_checkpoint_every_method_reads(tmp_path) -> None:
    torch.manual_seed(2)
    teacher = RoboGNN(hidden=16, heads=2).eval()
    problems = generate("temporal", "small-r2", 3, seed=7)
    val = generate("temporal", "small-r2", 2, seed=8)
    s = distill.DistillSettings(hidden=8, heads=2, rounds=1, epochs=1, batch_size=8, seed=3)
    out = tmp_path / "student.pt"
    model, history = distill.distill(teacher, problems, val, out, s, show_progress=False)
    assert len(history) == 2 and all(np.isfinite(h["loss"]) for h in history)
    assert out.with_suffix(".png").stat().st_size > 0
    data = load_checkpoint(out)
    assert (data["settings"]["hidden"], data["settings"]["heads"]) == (8, 2)
    assert data["settings"]["extra"]["round_1_states"] > 0
    # the loop is seeded: a second run gives the same weights
    again, _ = distill.distill(teacher, problems, val, tmp_path / "again.pt",
                               distill.DistillSettings(hidden=8, heads=2, rounds=1, epochs=1, batch_size=8, seed=3),
                               show_progress=False)
    for (k, a), b in zip(model.state_dict().items(), again.state_dict().values(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0, msg=k)
    res = solve(val[0], "gnn", checkpoint=str(out))
    assert res.status in (Status.FEASIBLE, Status.UNKNOWN)
    if res.status is Status.FEASIBLE:
        assert validate(val[0], res.schedule) == []


def test_shipped_fast_checkpoint_is_narrow_and_scores_as_its_training_forward() -> None:
    model, info = policy.load_model("fast")
    assert (info["settings"]["hidden"], info["settings"]["heads"]) == (32, 4)
    assert info["settings"]["extra"]["best_epoch"] >= 1
    assert policy.SHIPPED["fast"].stat().st_size < 2**20
    problem = generate("temporal", "medium-r5", 1, seed=9)[0]
    state = ScheduleState(problem)
    g = state.graph()
    with torch.inference_mode():
        np.testing.assert_allclose(FastScorer(model)(g).numpy(), model(collate([g])).numpy(), rtol=1e-4, atol=1e-3)


@pytest.mark.parametrize("method", ["gnn", "gnn+ls"])
def test_fast_checkpoint_by_name_gives_valid_schedules(method: str) -> None:
    problem = generate("temporal", "medium-r5", 1, seed=11)[0]
    res = solve(problem, method, time_limit=5.0, threads=1, checkpoint="fast")
    assert res.status.has_schedule or res.status is Status.UNKNOWN
    if res.status.has_schedule:
        assert validate(problem, res.schedule) == []


def test_gnn_picks_the_network_by_size_unless_one_is_named() -> None:
    """No checkpoint named: the original network below ``policy.FAST_FROM_TASKS`` tasks,
    the distilled one from there on (the same schedule as naming it); a named one wins."""
    small = generate("temporal", "small-r2", 1, seed=11)[0]
    large = generate("temporal", "large-r5", 1, seed=11)[0]
    assert len(small.tasks) < policy.FAST_FROM_TASKS <= len(large.tasks)
    assert policy.default_checkpoint(small) == "default" and policy.default_checkpoint(large) == "fast"
    for problem, expected in ((small, "default"), (large, "fast")):
        auto = solve(problem, "gnn", time_limit=60.0, threads=1)
        named = solve(problem, "gnn", time_limit=60.0, threads=1, checkpoint=expected)
        assert auto.metrics["checkpoint"] == named.metrics["checkpoint"] == expected
        assert auto.objective == named.objective
        if auto.schedule is not None:
            assert auto.schedule == named.schedule and validate(problem, auto.schedule) == []
    other = solve(large, "gnn", time_limit=5.0, threads=1, checkpoint="default")
    assert other.metrics["checkpoint"] == "default"


def distill_cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str]:
    """``robosched train temporal-distill ARGS`` as the console script runs it: (exit code, stderr)."""
    from robosched import cli

    with pytest.raises(SystemExit) as exc:
        cli.main(["train", "temporal-distill", *args])
    return int(exc.value.code or 0), capsys.readouterr().err


def test_cli_distill_rejects_a_width_the_heads_do_not_divide(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "s.pt"
    code, err = distill_cli(capsys, "--hidden", "30", "--heads", "4", "--out", str(out))
    assert code != 0 and not out.exists()
    assert "--hidden" in err


def test_cli_distill_names_a_missing_teacher_by_its_option(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "s.pt"
    code, err = distill_cli(capsys, "--teacher", str(tmp_path / "none.pt"), "--out", str(out))
    assert code == 2 and not out.exists()
    assert "--teacher" in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
