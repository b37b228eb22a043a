"""Teacher plans: chunk files that resume, replay exactly, and teach the policy."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from policy_helpers import SMALL

from evrp_eps.learning.checkpoint import save_policy
from evrp_eps.learning.config import TrainConfig
from evrp_eps.learning.decoding import play
from evrp_eps.learning.env import EVRPEnv
from evrp_eps.learning.policy import NodeSelector
from evrp_eps.learning.teacher import load_teacher_plans, make_teacher_plans, read_chunk
from evrp_eps.learning.train import Trainer
from evrp_eps.problem.generators import generate_instance
from evrp_eps.solvers import Greedy, Saving, replay, solve


def tiny_config(**kw) -> TrainConfig:
    base = dict(presets=("syn-bs-8",), horizons_h=(6.0,), batches_per_epoch=2, batch_size=4,
                samples_per_instance=2, valid_size=4, seed=5,
                policy_overrides=tuple(SMALL.to_dict().items()))
    return TrainConfig(**{**base, **kw})


def test_chunks_hold_replayable_plans_and_a_rerun_keeps_them(tmp_path):
    paths = make_teacher_plans(tmp_path, "syn-bs-8", 5, 3, 6.0, Greedy(), chunk=2,
                               progress=False)
    assert [p.name for p in paths] == [f"teacher-syn-bs-8-T6-seed3-{i:06d}.npz" for i in (0, 2, 4)]
    chunks = load_teacher_plans(tmp_path)
    assert [len(c.plans) for c in chunks] == [2, 2, 1]
    for chunk in chunks:
        assert chunk.solver == repr(Greedy()) and chunk.cpu_s > 0
        for i, (data, plan, obj) in enumerate(zip(chunk.instances(), chunk.plans, chunk.objs)):
            assert data.name == f"syn-bs-8/seed3/{chunk.first + i}" and data.horizon_h == 6.0
            result = replay(data, plan)
            assert result.metrics.obj == pytest.approx(obj, abs=1e-9)
            assert [list(s) for s in result.plan] == plan
    stamps = [p.stat().st_mtime_ns for p in paths]
    make_teacher_plans(tmp_path, "syn-bs-8", 5, 3, 6.0, Greedy(), chunk=2, progress=False)
    assert [p.stat().st_mtime_ns for p in paths] == stamps  # kept, not solved again


def test_a_rerun_with_another_teacher_is_refused(tmp_path):
    """Regression: a rerun with another solver kept the first solver's chunks
    without a word, so its plans passed for the new teacher's."""
    make_teacher_plans(tmp_path, "syn-bs-8", 2, 3, 6.0, Greedy(), chunk=2, progress=False)
    with pytest.raises(ValueError, match="holds plans of Greedy.*not of Saving"):
        make_teacher_plans(tmp_path, "syn-bs-8", 2, 3, 6.0, Saving(), chunk=2, progress=False)


def test_a_rerun_with_another_solver_seed_is_refused(tmp_path):
    """Regression: a chunk did not record the teacher's solver seed, so a rerun
    with another seed kept the plans made with the first one."""
    make_teacher_plans(tmp_path, "syn-bs-8", 2, 3, 6.0, "random:4", chunk=2, progress=False,
                       solver_seed=1)
    assert read_chunk(next(tmp_path.glob("teacher-*.npz"))).solver_seed == 1
    make_teacher_plans(tmp_path, "syn-bs-8", 2, 3, 6.0, "random:4", chunk=2, progress=False,
                       solver_seed=1)  # the same seed: kept
    with pytest.raises(ValueError, match="made with solver seed 1, not 2"):
        make_teacher_plans(tmp_path, "syn-bs-8", 2, 3, 6.0, "random:4", chunk=2,
                           progress=False, solver_seed=2)


def test_a_kept_chunk_with_fewer_plans_than_its_instances_is_refused(tmp_path):
    """Regression: the last chunk of a run with a smaller n was kept by a run with
    a larger one, so the instances it lacked were silently never solved."""
    make_teacher_plans(tmp_path, "syn-bs-8", 3, 3, 6.0, Greedy(), chunk=2, progress=False)
    with pytest.raises(ValueError, match="holds 1 plans, not the 2 of instances 2..3"):
        make_teacher_plans(tmp_path, "syn-bs-8", 4, 3, 6.0, Greedy(), chunk=2, progress=False)


def test_a_damaged_or_foreign_chunk_is_refused(tmp_path):
    bad = tmp_path / "teacher-x.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a teacher chunk file"):
        read_chunk(bad)
    with pytest.raises(ValueError, match="no teacher chunk files"):
        load_teacher_plans(tmp_path / "empty")


def test_teacher_forcing_follows_the_plans_exactly():
    data = [generate_instance("syn-bs-8", 4, i, horizon_h=6.0) for i in range(3)]
    plans = [[list(s) for s in solve(d, Greedy()).plan] for d in data]
    torch.manual_seed(0)
    played = play(NodeSelector(SMALL), EVRPEnv(data, teacher_plans=plans), "teacher")
    for e, d in enumerate(data):
        assert played.plan(e, d.n_ev) == plans[e]
        assert played.obj[e] == pytest.approx(solve(d, Greedy()).metrics.obj, abs=1e-9)
    assert 0 <= played.agreement <= 1


def test_a_teacher_plan_that_runs_out_is_an_error_not_a_repeat():
    """Regression: a sequence as long as the longest one, once used up, read its
    own last node again (the position was clamped onto it): here every EV's plan
    is one wait at its start CS, which then repeated, visitable, to the horizon."""
    data = [generate_instance("syn-bs-8", 4, 0, horizon_h=6.0)]
    d = data[0]
    plan = [[d.n_bs + int(d.ev_start_cs[k])] for k in range(d.n_ev)]
    with pytest.raises(ValueError, match=r"does not replay: EV 0 \('ev0'\) at step 1, t = "
                                         r"0\.\d+ h: its sequence ends there"):
        play(NodeSelector(SMALL), EVRPEnv(data, teacher_plans=[plan]), "teacher")


def test_a_teacher_plan_that_does_not_replay_is_an_error():
    data = [generate_instance("syn-bs-8", 4, 0, horizon_h=6.0)]
    plan = [list(s) for s in solve(data[0], Greedy()).plan]
    first = next(k for k, s in enumerate(plan) if s)
    plan[first][0] = plan[first][0] + 1000  # no such node
    with pytest.raises(ValueError, match=rf"teacher plan of episode 0 .* does not replay: EV "
                                         rf"{first} .* at step 0, t = 0 h: node \d+ is no node"):
        play(NodeSelector(SMALL), EVRPEnv(data, teacher_plans=[plan]), "teacher")
    with pytest.raises(ValueError, match="expected 1 plans of"):
        EVRPEnv(data, teacher_plans=[plan[:-1]])


def test_training_on_teacher_plans_imitates_them_and_starts_from_init_policy(tmp_path):
    make_teacher_plans(tmp_path / "teacher", "syn-bs-8", 4, 3, 6.0, Greedy(), progress=False)
    torch.manual_seed(1)
    start = NodeSelector(SMALL)
    save_policy(start, tmp_path / "start.pt")
    cfg = tiny_config(teacher=str(tmp_path / "teacher"), init_policy=str(tmp_path / "start.pt"),
                      epochs=2, imitation_epochs=1, teacher_weight=0.5)
    trainer = Trainer(cfg, tmp_path / "run", device="cpu", progress=False)
    for a, b in zip(trainer.policy.state_dict().values(), start.state_dict().values()):
        assert torch.equal(a, b)
    instances, plans = trainer.teacher_batch(1, 0)
    greedy = {d.name: solve(d, Greedy()) for d in instances}
    assert all([list(s) for s in greedy[d.name].plan] == p for d, p in zip(instances, plans))
    row = trainer.train_batch(1, 0)  # imitation: the episodes follow the teacher's plans
    assert row["obj"] == pytest.approx(np.mean([greedy[d.name].metrics.obj for d in instances]))
    result = trainer.fit()
    assert [r["phase"] for r in result.log] == ["imitation", "rl"]
    assert all(r["cpu_s"] > 0 for r in result.log)
    assert 0 <= result.log[1]["teacher_agreement"] <= 1  # the RL epoch imitated too


def test_regression_a_refused_step_moves_the_teacher_plans_of_the_stepped_episodes_only():
    # the plan positions moved on in every episode before the simulator refused one,
    # so the refused episode's teacher then skipped its first node
    from evrp_eps.simulation import InvalidActionError

    data = [generate_instance("syn-bs-8", 4, i, horizon_h=6.0) for i in range(2)]
    plans = [[list(s) for s in solve(d, Greedy()).plan] for d in data]
    env = EVRPEnv(data, teacher_plans=plans)
    env.observe()
    first = env.teacher_actions().copy()
    forbidden = int(np.flatnonzero(~env.observe().mask[0])[0])
    with pytest.raises(InvalidActionError, match="episode 0"):
        env.step(np.array([forbidden, first[1]]))
    assert list(env.sim.state.n_steps) == [0, 1]  # (episode 1 took its step)
    env.observe()
    assert env.teacher_actions()[0] == first[0]  # episode 0's plan has not moved on
