"""benchmarks/time_to_policy.py drives `aerloco train` and `aerloco eval` as a user would, here through a
stand-in `aerloco` whose policies pass the tracking check from a 180 s time limit on."""

from __future__ import annotations

import json
import sys
import textwrap
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from time_to_policy import main, parse_limits, recorded_time_limit  # noqa: E402

# train: writes the run.json and metrics.jsonl of a run of 2 iterations per second of time limit;
# eval: tracking error 18 / limit m/s at every speed, exit 1 when it is not below --check-tracking
# (as `aerloco eval` does).
FAKE_AERLOCO = textwrap.dedent(
    """
    import json, sys
    from pathlib import Path
    args = sys.argv[1:]
    def opt(name):
        return args[args.index(name) + 1]
    if args[0] == "train":
        run = Path(opt("--logdir")) / opt("--run-name")
        run.mkdir(parents=True)
        limit = float(next(a for a in args if a.startswith("run.time_limit_s=")).split("=")[1])
        argv = ["cli.py", *args]
        card = "NVIDIA H100 80GB HBM3"
        (run / "run.json").write_text(json.dumps({"argv": argv, "card": card, "commit": "abc1234"}))
        rows = [{"iteration": i, "env_steps": i * 98304} for i in (1, int(2 * limit))]
        (run / "metrics.jsonl").write_text("".join(json.dumps(r) + "\\n" for r in rows))
    else:
        run, out = Path(args[1]), Path(opt("--out"))
        limit = float(json.loads((run / "run.json").read_text())["argv"][-1].split("=")[1])
        speeds = [float(v) for v in opt("--speeds").split(",")]
        rows = [{"command_vx": v, "tracking_error": 18.0 / limit, "survival": 1.0} for v in speeds]
        out.mkdir(parents=True, exist_ok=True)
        (out / "results.json").write_text(json.dumps({"speeds": rows}))
        sys.exit(int(18.0 / limit >= float(opt("--check-tracking"))))
    """
)


@pytest.fixture
def fake(tmp_path):
    script = tmp_path / "fake_aerloco.py"
    script.write_text(FAKE_AERLOCO)
    return f"{sys.executable} {script}"


def test_stops_at_the_first_limit_that_passes(fake, tmp_path):
    # errors 18 / limit: 0.15 at 120 s (not < 0.15: fails), 0.10 at 180 s (passes); 240 s never runs.
    runs = main(
        [
            "--time-limits",
            "240,120,180",
            "--aerloco",
            fake,
            "--logdir",
            str(tmp_path / "runs"),
            "--out",
            str(tmp_path / "out"),
        ]
    )
    assert [r["time_limit_s"] for r in runs] == [120.0, 180.0]
    assert [r["check"]["passed"] for r in runs] == [False, True]
    assert runs[1]["check"]["tracking_error_mps"] == [0.1] * 4
    assert runs[1]["check"]["speeds_mps"] == [0.5, 1.0, 1.5, 2.0]
    assert runs[1]["iterations"] == 360 and runs[1]["env_steps"] == 360 * 98304
    assert runs[1]["wall_s"] is not None and runs[1]["wall_s"] >= 0
    doc = json.loads((tmp_path / "out" / "h100-abc1234-time-to-policy.json").read_text())
    assert (doc["card"], doc["commit"], len(doc["runs"])) == ("h100", "abc1234", 2)


def test_all_runs_every_limit(fake, tmp_path):
    runs = main(
        [
            "--time-limits",
            "180,240",
            "--all",
            "--aerloco",
            fake,
            "--logdir",
            str(tmp_path),
            "--out",
            str(tmp_path),
        ]
    )
    assert [r["check"]["passed"] for r in runs] == [True, True]


def test_a_physics_variant_is_passed_to_train_and_named_in_its_file(fake, tmp_path):
    variant = "env.physics.joint_limits=false"
    args = ["--time-limits", "180", "--set", variant, "--aerloco", fake, "--logdir", str(tmp_path)]
    (run,) = main([*args, "--out", str(tmp_path / "out")])
    assert run["argv"][-4:] == ["--set", variant, "--set", "run.time_limit_s=180"]
    written = [p.name for p in (tmp_path / "out").iterdir()]
    assert written == ["h100-abc1234-time-to-policy-joint_limits-false.json"]


def test_from_run_checks_a_folder_and_reports_its_recorded_limit(fake, tmp_path):
    main(
        [
            "--time-limits",
            "200",
            "--aerloco",
            fake,
            "--logdir",
            str(tmp_path / "runs"),
            "--out",
            str(tmp_path),
        ]
    )
    (trained,) = (tmp_path / "runs").iterdir()
    (run,) = main(
        [
            "--from-run",
            str(trained),
            "--aerloco",
            fake,
            "--logdir",
            str(tmp_path / "checks"),
            "--out",
            str(tmp_path),
        ]
    )
    assert (run["time_limit_s"], run["wall_s"], run["check"]["passed"]) == (200.0, None, True)


@pytest.mark.parametrize("files", [{}, {"run.json": "{}"}, {"run.json": "{}", "metrics.jsonl": ""}])
def test_from_run_of_a_folder_without_a_finished_iteration_ends_with_one_line(tmp_path, files):
    folder = tmp_path / "run"
    folder.mkdir()
    for name, text in files.items():
        (folder / name).write_text(text)
    never = f"{sys.executable} -c 'raise SystemExit(3)'"  # the check must not start
    with pytest.raises(SystemExit, match="has no run.json or no metrics.jsonl row"):
        main(["--from-run", str(folder), "--aerloco", never, "--out", str(tmp_path)])


def test_recorded_time_limit_reads_the_set_arguments():
    assert recorded_time_limit({"argv": ["cli.py", "train", "--set", "run.time_limit_s=200"]}) == 200.0
    assert recorded_time_limit({"argv": ["cli.py", "train", "--set", "ppo.learning_rate=1e-4"]}) is None


@pytest.mark.parametrize("text", ["abc", "120,,180", "0,60"])
def test_bad_time_limits_end_with_one_line(text):
    with pytest.raises(SystemExit, match=f"--time-limits '{text}'"):
        parse_limits(text)
