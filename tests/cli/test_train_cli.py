"""evrp-eps train, and the rl solver's options, through main(argv)."""

from __future__ import annotations

import json

import pytest
import torch
from policy_helpers import SMALL, small_instances

from evrp_eps.cli.main import main
from evrp_eps.learning.checkpoint import save_policy
from evrp_eps.learning.policy import NodeSelector
from evrp_eps.problem.io import save_json

def tiny(epochs: int = 2) -> list[str]:
    return ["--presets", "syn-bs-8", "--horizons", "6", "--epochs", str(epochs),
            "--imitation-epochs", "1", "--batches-per-epoch", "1", "--batch-size", "2",
            "--samples-per-instance", "2", "--valid-size", "2", "--device", "cpu",
            "--no-progress"]


TINY = tiny()


def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_train_writes_checkpoints_log_and_best_policy(capsys, tmp_path):
    rc, out, err = run(capsys, "train", "-o", tmp_path / "run", *TINY)
    assert rc == 0, err
    assert "best epoch" in out and "epoch 2: valid obj" in out
    for name in ("last.pt", "best.pt", "log.csv"):
        assert (tmp_path / "run" / name).is_file(), name
    assert len((tmp_path / "run" / "log.csv").read_text().splitlines()) == 3
    # resume to one more epoch
    rc, out, err = run(capsys, "train", "-o", tmp_path / "run", *tiny(epochs=3), "--resume")
    assert rc == 0, err
    assert len((tmp_path / "run" / "log.csv").read_text().splitlines()) == 4


def test_resume_takes_the_options_the_run_was_started_with(capsys, tmp_path):
    """Regression: --resume checked the defaults of the options not given again
    (imitation_epochs = 8 > epochs = 3) before reading the stored ones."""
    assert run(capsys, "train", "-o", tmp_path, *TINY)[0] == 0
    rc, _, err = run(capsys, "train", "-o", tmp_path, "--resume", "--epochs", "3",
                     "--device", "cpu", "--no-progress")
    assert rc == 0, err
    assert len((tmp_path / "log.csv").read_text().splitlines()) == 1 + 3
    rc, _, err = run(capsys, "train", "-o", tmp_path, "--resume", "--lr", "0.5",
                     "--device", "cpu", "--no-progress")
    assert rc == 2 and "lr (stored 0.0001, now 0.5)" in err


def test_regression_resume_takes_the_threads_and_device_the_run_trained_with(capsys, tmp_path):
    """--resume left --threads (and --device) to their defaults: a run started on
    one thread resumed on torch's default, and its weights came out different."""
    from evrp_eps.learning.train import stored_run_settings

    before = torch.get_num_threads()
    try:
        assert run(capsys, "train", "-o", tmp_path, *TINY, "--threads", "1")[0] == 0
        assert stored_run_settings(tmp_path) == {"device": "cpu", "threads": 1}
        torch.set_num_threads(2)
        rc, _, err = run(capsys, "train", "-o", tmp_path, "--resume", "--epochs", "3",
                         "--no-progress")
        assert rc == 0, err
        assert torch.get_num_threads() == 1
        assert stored_run_settings(tmp_path) == {"device": "cpu", "threads": 1}
    finally:
        torch.set_num_threads(before)


def test_train_refuses_to_overwrite_a_run(capsys, tmp_path):
    assert run(capsys, "train", "-o", tmp_path, *TINY)[0] == 0
    rc, _, err = run(capsys, "train", "-o", tmp_path, *TINY)
    assert rc == 2 and "--resume" in err and len(err.strip().splitlines()) == 1


def test_train_bad_option_names_it(capsys, tmp_path):
    rc, _, err = run(capsys, "train", "-o", tmp_path, *TINY, "--presets", "syn-xx")
    assert rc == 2 and "syn-xx" in err
    rc, _, err = run(capsys, "train", "-o", tmp_path, *TINY, "--imitation-epochs", "5")
    assert rc == 2 and "imitation_epochs" in err


def test_regression_train_errors_name_the_flags(capsys, tmp_path):
    # "--epochs 5" read "imitation_epochs = 8 must be in [0, epochs = 5]": the user
    # never wrote 8; a bad --device and -o gave the library's or the OS's words
    (tmp_path / "inst.json").write_text("{}")
    for argv, message in (
            (["--epochs", "5"], "train config: imitation_epochs = 8 must be in [0, epochs = 5] "
                                "(on the command line: --epochs 5; --imitation-epochs, not "
                                "given: 8)"),
            (["--horizons=-5,12"], "train config: field 'horizons_h' = -5.0 must be a finite "
                                   "number > 0 (on the command line: --horizons -5,12)"),
            (["--device", "gpu"], "--device gpu: device = 'gpu' must be 'auto', 'cpu' or "
                                  "'cuda[:N]'"),
            (["-o", tmp_path / "inst.json"], f"-o {tmp_path / 'inst.json'}: a file of that name "
                                             "exists; give a folder")):
        out = [] if "-o" in argv else ["-o", tmp_path / "run"]
        rc, _, err = run(capsys, "train", *out, *argv)
        assert rc == 2 and err.strip() == f"evrp-eps: error: {message}", err
    assert not (tmp_path / "run").exists()


def test_train_policy_options_change_the_policy_configuration(capsys, tmp_path):
    """A configuration other than the named ones needed Python (policy_overrides)."""
    rc, _, err = run(capsys, "train", "-o", tmp_path / "run", *tiny(epochs=1),
                     "--policy-option", "embed_dim=32", "--policy-option", "static_encoder=false",
                     "--policy-option", "tanh_clip=5")
    assert rc == 0, err
    stored = torch.load(tmp_path / "run" / "last.pt", weights_only=False)
    assert dict(stored["train_config"]["policy_overrides"]) == {
        "embed_dim": 32, "static_encoder": False, "tanh_clip": 5.0}
    assert stored["config"]["embed_dim"] == 32 and not stored["config"]["static_encoder"]
    for option, message in [
            ("embed_dims=8", "--policy-option: unknown field 'embed_dims'; did you mean "
                             "'embed_dim'?"),
            ("embed_dim=big", "--policy-option: embed_dim = 'big' must be an integer"),
            ("static_encoder=maybe", "--policy-option: static_encoder = 'maybe' must be "
                                     "true/false"),
            ("embed_dim", "--policy-option 'embed_dim': expected NAME=VALUE"),
            ("n_heads=3", "embed_dim = 64 is not a multiple of n_heads = 3")]:
        rc, _, err = run(capsys, "train", "-o", tmp_path / "bad", *TINY, "--policy-option",
                         option)
        assert rc == 2 and message in err and len(err.strip().splitlines()) == 1, err
    rc, _, err = run(capsys, "train", "-o", tmp_path / "bad", *TINY, "--policy-option",
                     "ff_dim=8", "--policy-option", "ff_dim=16")
    assert rc == 2 and "--policy-option ff_dim is given twice" in err


def test_train_from_teacher_plans_and_the_shipped_policy(capsys, tmp_path):
    from evrp_eps.learning.teacher import make_teacher_plans
    from evrp_eps.solvers import Greedy

    make_teacher_plans(tmp_path / "teacher", "syn-bs-8", 2, 0, 6.0, Greedy(), progress=False)
    rc, out, err = run(capsys, "train", "-o", tmp_path / "run", *TINY, "--teacher",
                       tmp_path / "teacher", "--teacher-weight", "0.5", "--init-policy",
                       "fast")
    assert rc == 0, err
    stored = torch.load(tmp_path / "run" / "last.pt", weights_only=False)["train_config"]
    assert stored["teacher"] == str(tmp_path / "teacher") and stored["teacher_weight"] == 0.5
    rc, _, err = run(capsys, "train", "-o", tmp_path / "none", *TINY, "--teacher",
                     tmp_path / "nowhere")
    assert rc == 2 and "no teacher chunk files" in err and len(err.strip().splitlines()) == 1
    rc, _, err = run(capsys, "train", "-o", tmp_path / "bad", *TINY, "--init-policy",
                     tmp_path / "missing.pt")
    assert rc == 2 and "missing.pt" in err and len(err.strip().splitlines()) == 1


def test_solve_with_a_given_policy_and_sampling(capsys, tmp_path):
    torch.manual_seed(0)
    policy = tmp_path / "p.pt"
    save_policy(NodeSelector(SMALL), policy)
    inst = tmp_path / "i.json"
    save_json(small_instances(1)[0], inst)
    out = tmp_path / "sol.json"
    rc, text, err = run(capsys, "solve", inst, "--solver", "rl:8", "--policy", policy, "-o", out)
    assert rc == 0, err
    sol = json.loads(out.read_text())
    assert sol["solver"] == "rl:8[p]" and sol["stats"]["samples"] == 8  # the policy named


def test_missing_policy_file_is_one_line(capsys, tmp_path):
    rc, _, err = run(capsys, "solve", "example", "--solver", "rl", "--policy", tmp_path / "no.pt")
    assert rc == 2 and "no.pt" in err and len(err.strip().splitlines()) == 1


class Started(Exception):
    """Raised by a stand-in for train(): the command got as far as training."""


def test_every_option_reaches_the_training_config(capsys, tmp_path, monkeypatch):
    import evrp_eps.learning.train as training

    seen = {}

    def train(config, out, **kwargs):
        seen.update(config=config, out=out, **kwargs)
        raise Started

    monkeypatch.setattr(training, "train", train)
    data = tmp_path / "data.json"
    valid = tmp_path / "valid.json"
    for path in (data, valid):
        save_json(small_instances(2)[0], path)
    with pytest.raises(Started):
        run(capsys, "train", "-o", tmp_path / "run", "--config", "paper", "--baseline", "shared",
            "--imitation-lr", "0.002", "--grad-clip", "0.5", "--dataset", data,
            "--valid-dataset", valid, "--horizons", "6", "--seed", "7", "--lr", "0.0003",
            "--no-progress", "--device", "cpu")
    c = seen["config"]
    assert (c.policy, c.baseline, c.imitation_lr, c.grad_clip) == ("paper", "shared", 0.002, 0.5)
    assert (c.dataset, c.valid_dataset) == (str(data), str(valid))
    assert (c.horizons_h, c.seed, c.lr) == ((6.0,), 7, 0.0003)
    assert seen["device"] == "cpu" and seen["progress"] is False
