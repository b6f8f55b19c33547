"""The installed package stands on its own: its data inside the wheel, typed, with
Python-style errors naming the keyword."""

import filecmp
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import mixrl

CHECKOUT_DATA = Path(__file__).resolve().parents[2] / "data"


def same_tree(a, b):
    """Every file under a and b, byte for byte, and no other."""
    cmp = filecmp.dircmp(a, b)
    if cmp.left_only or cmp.right_only or cmp.funny_files:
        return False
    _, mismatch, errors = filecmp.cmpfiles(a, b, cmp.common_files, shallow=False)
    return not mismatch and not errors and all(same_tree(Path(a) / d, Path(b) / d) for d in cmp.common_dirs)


def test_the_wheel_holds_the_bundled_data():
    bundled = Path(mixrl.bundled_data_dir())
    assert bundled.parent == Path(mixrl.__file__).parent
    assert (bundled / "capabilities" / "terrains.csv").is_file()
    assert same_tree(bundled, CHECKOUT_DATA)


def copy_package(root):
    """A copy of the installed package in root/site (its data: root/site/mixrl/data) and
    an empty working directory root/work."""
    shutil.copytree(Path(mixrl.__file__).parent, root / "site" / "mixrl")
    (root / "work").mkdir()
    return root / "site" / "mixrl" / "data"


def run_copy(root, code):
    """Python in root/work, MIXRL_DATA_DIR unset, importing the copy in root/site."""
    env = {k: v for k, v in os.environ.items() if k != "MIXRL_DATA_DIR"}
    env["PYTHONPATH"] = str(root / "site")
    return subprocess.run([sys.executable, "-c", code], cwd=root / "work", env=env, capture_output=True, text=True)


def test_an_env_reads_the_package_s_own_data(tmp_path):
    code = "import mixrl; e = mixrl.parallel_env(map='library'); e.reset(seed=1); print(mixrl.__file__)"
    copy_package(tmp_path)
    ok = run_copy(tmp_path, code)
    assert ok.returncode == 0, ok.stderr
    assert ok.stdout.strip().startswith(str(tmp_path / "site"))
    # The copy's data is what it reads: with its maps gone, the map is missing there,
    # although the checkout's data/ (compiled into the extension as the last resort) has it.
    shutil.rmtree(tmp_path / "site" / "mixrl" / "data" / "maps")
    (tmp_path / "site" / "mixrl" / "data" / "maps").mkdir()
    gone = run_copy(tmp_path, code)
    assert gone.returncode != 0
    assert str(tmp_path / "site" / "mixrl" / "data" / "maps") in gone.stderr, gone.stderr


def test_a_data_dir_that_is_not_a_directory_names_the_keyword(tmp_path):
    with pytest.raises(mixrl.MixrlError, match=f"^data_dir: {tmp_path / 'nowhere'} is not a directory$"):
        mixrl.parallel_env(data_dir=tmp_path / "nowhere")
    with pytest.raises(mixrl.MixrlError, match="^data_dir: .* is not a directory$"):
        mixrl.teams(data_dir=tmp_path / "nowhere")


def test_the_stubs_match_the_extension():
    # mypy's stubtest: every name, signature and property of the compiled module as the
    # stub (mixrl/_mixrl.pyi) declares it, nothing missing on either side.
    r = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "mixrl._mixrl"], capture_output=True, text=True
    )
    assert r.returncode == 0, r.stdout + r.stderr


def test_a_type_checker_reads_the_package_s_types(tmp_path):
    # py.typed and the stubs: a misuse is a type error, the same code used right is not.
    right = "import mixrl\nk: int = mixrl.episode_seed(1, 2)\nenv = mixrl.parallel_env()\n"
    wrong = "import mixrl\nk: str = mixrl.episode_seed('1', 2)\n"
    for name, code in (("right", right), ("wrong", wrong)):
        (tmp_path / f"{name}.py").write_text(code)
    args = [sys.executable, "-m", "mypy", "--no-incremental", "--cache-dir", os.devnull]
    ok = subprocess.run(args + [str(tmp_path / "right.py")], capture_output=True, text=True, cwd=tmp_path)
    assert ok.returncode == 0, ok.stdout
    bad = subprocess.run(args + [str(tmp_path / "wrong.py")], capture_output=True, text=True, cwd=tmp_path)
    assert bad.returncode == 1, bad.stdout
    assert 'Argument 1 to "episode_seed" has incompatible type "str"; expected "int"' in bad.stdout
    assert 'Incompatible types in assignment (expression has type "int", variable has type "str")' in bad.stdout


def test_errors_name_the_keyword_not_the_cli_flag():
    with pytest.raises(TypeError, match=r"^top: expected a whole number, got 'five' \(str\)$"):
        mixrl.teams(top="five")
    with pytest.raises(TypeError, match=r"^xi: expected a number, got \[0.5\] \(list\)$"):
        mixrl.plan(xi=[0.5])
    with pytest.raises(ValueError, match="^action_repeat: -1 is negative$"):
        mixrl.parallel_env(action_repeat=-1)
    with pytest.raises(TypeError, match="unexpected keyword argument 'bogus_option'"):
        mixrl.parallel_env(bogus_option=1)
    # The library's messages start with the CLI's flag; from Python they name the keyword.
    with pytest.raises(mixrl.MixrlError, match=r"^map: unknown map 'atlantis' \(bundled in .*maps: .*risman_plaza"):
        mixrl.parallel_env(map="atlantis")
    with pytest.raises(mixrl.MixrlError, match=r"^size: '2\.\.x' is not N or MIN\.\.MAX$"):
        mixrl.teams(size="2..x")
    with pytest.raises(mixrl.MixrlError, match=r"^time_limit: "):
        mixrl.plan(time_limit=-1.0)


def test_scenario_and_training_name_their_schema_and_config_is_the_old_name(tmp_path):
    scenario = tmp_path / "s.toml"
    scenario.write_text("[model]\nxi = 0.6\n")
    new = mixrl.teams(map="library", top=3, scenario=scenario)
    assert new == mixrl.teams(map="library", top=3, config=scenario)
    assert new != mixrl.teams(map="library", top=3)  # xi 0.6: fewer teams proficient
    assert mixrl.proficiency("library", "police1+police2", scenario=scenario)[0]["proficient"] is False
    training = tmp_path / "t.toml"
    training.write_text("[learn]\ndemo_episodes = 7\n")
    env = mixrl.parallel_env(training=training)
    assert "demo_episodes = 7" in env.config_toml
    assert env.config_toml == mixrl.parallel_env(config=training).config_toml
    assert mixrl.VecEnv(2, training=training).num_envs == 2
    with pytest.raises(TypeError, match="scenario and config are the same keyword"):
        mixrl.plan(scenario=scenario, config=scenario)
    with pytest.raises(TypeError, match="training and config are the same keyword"):
        mixrl.parallel_env(training=training, config=training)
