import subprocess
import sys

from cameo_mcmc.cli import main


def test_demo_prints_a_row_per_env(capsys):
    assert main(["demo", "--chains", "2", "--episodes", "3"]) == 0
    out = capsys.readouterr().out
    for name in ("cartpole", "acrobot", "cliff", "gridworld"):
        assert name in out


def test_run_prints_per_chain_table(capsys):
    assert main(["run", "gridworld", "--chains", "2", "--steps", "5", "--num-episodes", "3",
                 "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "acceptance" in out and "solved threshold" in out
    assert len([l for l in out.splitlines() if l.strip().startswith(("0 ", "1 "))]) == 2


def test_bad_input_is_one_line_and_status_2(capsys):
    assert main(["run", "nope"]) == 2
    err = capsys.readouterr().err
    assert "unknown model" in err and "Traceback" not in err
    assert main(["run", "cliff", "--sigma", "-1", "--no-progress"]) == 2
    assert "sigma must be > 0" in capsys.readouterr().err
    assert main(["run", "cliff", "--chains", "0"]) == 2


def test_help_on_every_command():
    for args in ([], ["demo"], ["run"]):
        r = subprocess.run([sys.executable, "-m", "cameo_mcmc.cli", *args, "--help"],
                           capture_output=True, text=True)
        assert r.returncode == 0 and "usage" in r.stdout
