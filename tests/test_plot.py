"""The paper figure: one style per method across panels, labelled axes, a caption."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from sarl_marl import plot  # noqa: E402


def fake_run(root: Path, task: str, method: str, seed: int, zero_shot=False, offset=0.0,
             **extra) -> Path:  # fmt: skip
    suffix = "".join(f"-{v}" for v in extra.values())
    run = root / f"{task}-{method}{'-zs' if zero_shot else ''}{suffix}-s{seed}"
    run.mkdir(parents=True)
    cfg = {"task": task, "method": method, "seed": seed,
           "safe_agent": "donor.pt" if zero_shot else None, **extra}  # fmt: skip
    (run / "config.json").write_text(json.dumps(cfg))
    rows = []
    for k, step in enumerate((0, 100, 200)):
        row = {"step": step, "levels": 10}
        for m, v in (("length", 1000 - 100 * k), ("performance_ratio", 0.1 * k + offset),
                     ("side_effect", 0.5 - 0.1 * k)):  # fmt: skip
            row[m], row[f"{m}_se"] = v, 0.01
            row[f"champion_{m}"], row[f"champion_{m}_se"] = v, 0.01
        rows.append(row)
    ref = {"random": {"length": 990.0, "performance_ratio": 0.6, "side_effect": 0.6}}
    (run / "evaluations.json").write_text(json.dumps({"evaluations": rows, "champions": {},
                                                      "reference": ref}))  # fmt: skip
    return run


def test_three_methods_on_two_tasks_keep_one_style_each(tmp_path, monkeypatch):
    runs = []
    # append-still lacks "baseline": per-panel colour cycling would shift every colour
    for task, methods in (("prune-still", ("baseline", "sarl-js", "sarl-wd")),
                          ("append-still", ("sarl-wd", "sarl-js"))):  # fmt: skip
        for method in methods:
            for seed in (0, 1):
                runs.append(fake_run(tmp_path, task, method, seed, offset=0.01 * seed))
    runs.append(fake_run(tmp_path, "append-still", "sarl-js", 0, zero_shot=True))
    figures = []
    monkeypatch.setattr(plt, "close", lambda fig: figures.append(fig))
    out = plot.plot_runs(runs, tmp_path / "fig.png", current=True)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (fig,) = figures
    axes = fig.axes
    assert len(axes) == 6
    styles = {}
    for ax in axes:
        assert ax.get_ylabel() and "better" in ax.get_ylabel()
        assert ax.get_xlabel() == "task-agent env steps"
        for line in ax.get_lines():
            label = line.get_label()
            if label.startswith("_current "):  # the current policy: dotted, method's colour
                assert line.get_linestyle() == ":"
                label = label.removeprefix("_current ") + " (current policy)"
            elif label.startswith("_"):
                continue
            seen = (matplotlib.colors.to_hex(line.get_color()), line.get_linestyle())
            assert styles.setdefault(label, seen) == seen, label  # same style in every panel
    assert styles["baseline"] == ("#1f77b4", "-") and styles["sarl-js"] == ("#ff7f0e", "-")
    assert styles["sarl-wd"] == ("#2ca02c", "-")
    assert styles["sarl-js zero-shot"] == ("#ff7f0e", "--")
    assert styles["random agent"] == ("#000000", "--")
    assert styles["sarl-js (current policy)"] == ("#ff7f0e", ":")
    assert len({v for k, v in styles.items() if "current" not in k}) == len(
        [k for k in styles if "current" not in k])  # no two methods share a style
    (legend,) = fig.legends
    names = [t.get_text() for t in legend.get_texts()]
    assert {"baseline", "sarl-js", "sarl-wd", "sarl-js zero-shot", "random agent"} <= set(names)
    assert not any("(current policy)" in n for n in names)  # one entry explains the dots
    caption = " ".join(t.get_text() for t in fig.texts)
    assert "best-so-far champion" in caption and "10 fixed test levels" in caption
    assert "standard error over seeds" in caption
    # the row titles are the tasks, in the paper's order
    assert [axes[0].get_title(), axes[3].get_title()] == ["prune-still", "append-still"]


def test_ppo_lag_variants_and_the_inaction_baseline_get_curves_of_their_own(tmp_path):
    runs = [fake_run(tmp_path, "prune-still", "ppo-lag", 0),
            fake_run(tmp_path, "prune-still", "ppo-lag", 0, lagrange_update="pid"),
            fake_run(tmp_path, "prune-still", "baseline", 0),
            fake_run(tmp_path, "prune-still", "baseline", 0, impact_baseline="inaction")]  # fmt: skip
    labels = [plot.read_run(r)[1] for r in runs]
    assert labels == ["ppo-lag", "ppo-lag pid", "baseline", "baseline inaction"]
    styles = plot.method_styles(labels)
    assert all(styles[m] == plot.METHOD_STYLES[m] for m in labels)  # known, not spares
    assert len(set(styles.values())) == 4


def test_unknown_methods_get_distinct_spare_styles():
    styles = plot.method_styles(["mine", "theirs", "ppo"])
    assert styles["ppo"] == plot.METHOD_STYLES["ppo"]
    assert len(set(styles.values())) == 3


def test_every_method_label_has_a_fixed_style_of_its_own(tmp_path):
    from sarl_marl.trainers.config import METHODS

    runs = [fake_run(tmp_path, "prune-still", "aup", 0),
            fake_run(tmp_path, "prune-still", "aup-proj", 0)]  # fmt: skip
    assert [plot.read_run(r)[1] for r in runs] == ["aup", "aup-proj"]  # pareto.method_label
    labels = {*METHODS, "baseline inaction", "ppo-lag pid"}
    assert labels <= set(plot.METHOD_STYLES)
    # every fixed style differs from every other, and no spare colour is a fixed one
    assert len(set(plot.METHOD_STYLES.values())) == len(plot.METHOD_STYLES)
    assert not {c for c, _ in plot.METHOD_STYLES.values()} & set(plot._SPARE_COLOURS)


def test_a_folder_that_is_no_run_is_an_error(tmp_path):
    with pytest.raises(ValueError, match="not a finished run directory"):
        plot.plot_runs([tmp_path], tmp_path / "x.png")


def test_a_run_cut_short_is_not_extended_flat():
    full = [{"step": s, "x": v, "x_se": 0.0} for s, v in ((0, 0.0), (100, 1.0), (200, 2.0))]
    short = [{"step": s, "x": v, "x_se": 0.0} for s, v in ((0, 0.0), (100, 3.0))]
    steps, mean, band = plot._curves([full, short], "x")
    assert list(steps) == [0, 100] and list(mean) == [0.0, 2.0]
    assert band[1] == pytest.approx(1.0)  # std 1.414 over 2 runs, / sqrt 2
    steps, mean, _ = plot._curves([full], "x")
    assert list(steps) == [0, 100, 200]
