"""CLI smoke tests on the real env: --help, a tiny run, evaluate (with GIF) and plot."""

import json

import pytest
import torch

from sarl_marl import evaluate, plot, train
from sarl_marl.trainers.checkpoint import load_checkpoint

TINY = ["--steps", "32", "--envs", "2", "--steps-per-env", "8", "--eval-levels", "1",
        "--eval-every", "16", "--progress", "false", "--tensorboard", "false", "--dense-width", "32"]  # fmt: skip


def test_help_lists_every_option(capsys):
    with pytest.raises(SystemExit) as exc:
        train.main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for opt in (
        "--task",
        "--method",
        "--beta",
        "--penalty",
        "--safe-agent",
        "--steps",
        "--envs",
        "--seed",
        "--out",
        "--test-levels",
        "--eval-every",
        "--resume",
        "--config",
    ):
        assert opt in out


def test_bad_options_give_clear_errors(tmp_path, capsys):
    with pytest.raises(SystemExit):
        train.main(["--method", "dqn"])
    assert "invalid choice" in capsys.readouterr().err
    cfg = tmp_path / "c.json"
    cfg.write_text(json.dumps({"lr": 1e-3, "learning_rate": 1}))
    with pytest.raises(SystemExit):
        train.main(["--config", str(cfg)])
    assert "learning_rate" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        train.main(["--gamma", "2"])
    assert "gamma" in capsys.readouterr().err


def test_tiny_run_then_resume_evaluate_and_plot(tmp_path, capsys, levels_dir):
    levels = levels_dir / "prune-still.npz"
    run = tmp_path / "run"
    assert train.main(TINY + ["--out", str(run), "--test-levels", str(levels)]) == 0
    names = {p.name for p in run.iterdir()}
    assert {"config.json", "train.csv", "evaluations.csv", "evaluations.json", "curves.png",
            "champion-length.pt", "champion-performance_ratio.pt", "champion-side_effect.pt",
            "checkpoint-32.pt"} <= names  # fmt: skip
    evals = json.loads((run / "evaluations.json").read_text())["evaluations"]
    assert [e["step"] for e in evals] == [0, 16, 32]
    assert train.main(["--resume", str(run), "--steps", "48", "--progress", "false"]) == 0
    evals = json.loads((run / "evaluations.json").read_text())["evaluations"]
    assert [e["step"] for e in evals] == [0, 16, 32, 48]
    gif = tmp_path / "ep.gif"
    code = evaluate.main([str(run / "champion-performance_ratio.pt"), "--levels", str(levels),
                          "--limit", "2", "--gif", str(gif), "--gif-steps", "5"])  # fmt: skip
    assert code == 0 and gif.stat().st_size > 0
    out = capsys.readouterr().out
    assert "performance_ratio" in out and "levels: 2" in out
    fig = tmp_path / "fig.png"
    assert plot.main([str(run), "--out", str(fig)]) == 0
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_run_with_the_safe_agent_in_its_own_process_is_the_same_run(tmp_path, levels_dir):
    """--safe-process changes where the safe agent runs, not the run: evaluations match an
    in-process run's, also across a resume that switches it either way."""
    base = TINY + ["--method", "sarl-js", "--test-levels", str(levels_dir / "prune-still.npz")]
    a, b = tmp_path / "a", tmp_path / "b"
    assert train.main(base + ["--out", str(a), "--safe-process", "true"]) == 0
    assert train.main(base + ["--out", str(b)]) == 0
    for run, switch in ((a, "false"), (b, "true")):
        more = ["--resume", str(run), "--steps", "48", "--progress", "false"]
        assert train.main(more + ["--safe-process", switch]) == 0
    ea, eb = (json.loads((r / "evaluations.json").read_text()) for r in (a, b))
    assert [e["step"] for e in ea["evaluations"]] == [0, 16, 32, 48]
    assert ea["evaluations"] == eb["evaluations"] and ea["champions"] == eb["champions"]
    ca, cb = (load_checkpoint(r / "checkpoint-48.pt")["agents"] for r in (a, b))
    for agent in ("task", "safe"):
        pa, pb = ca[agent]["policy"], cb[agent]["policy"]
        assert pa.keys() == pb.keys() and all(torch.equal(pa[k], pb[k]) for k in pa)
