"""Issue 15 item 2: a bag folder whose storage file (.mcap or .db3) has no usable
metadata.yaml (missing, as a killed recorder leaves it, or not rosbag2 metadata) is
refused by every command that reads bags (compare, diagnose, identify), one line, exit 2,
saying to run ``piezo-openloop reindex BAG``; after that reindex every command reads it."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.cli.main import main
from piezo_openloop.io import RunData, load_run, write_run_bag

STORAGES = ("mcap", "sqlite3")
DAMAGE = {
    "no_metadata": None,
    "not_yaml": "rosbag2_bagfile_information: [version: 9\n",
    "not_rosbag2": "hello: world\n",
    "names_another_file": (
        "rosbag2_bagfile_information:\n  version: 9\n  relative_file_paths: [other.mcap]\n"
    ),
}


def _run(n: int = 400) -> RunData:
    t = np.arange(n) / 200.0
    v = 45.0 + 40.0 * np.sin(2 * np.pi * 0.5 * t)
    return RunData(
        time=t,
        reference=1.3e-6 * v,
        drive_voltage=v,
        displacement=1.3e-6 * v,
        sample_rate_hz=200.0,
    )


def _damaged(folder, storage, damage):
    write_run_bag(folder, _run(), storage=storage)
    meta = folder / "metadata.yaml"
    meta.unlink()
    if DAMAGE[damage] is not None:
        meta.write_text(DAMAGE[damage], encoding="utf-8")
    return folder


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    d = tmp_path_factory.mktemp("unfinalized")
    (d / "gain.yaml").write_text("/**:\n  ros__parameters:\n    static_gain_m_per_v: 1.3e-6\n")
    return d


COMMANDS = {
    "compare": ["compare", "{bag}", "--baseline", "{bag}"],
    "diagnose": ["diagnose", "--measured", "{bag}", "--model", "{d}/gain.yaml"],
    "identify": ["identify", "--data", "{bag}", "--out", "{d}/m.yaml"],
}


@pytest.mark.parametrize("damage", list(DAMAGE))
@pytest.mark.parametrize("storage", STORAGES)
@pytest.mark.parametrize("command", list(COMMANDS))
def test_every_command_says_to_reindex(bags, storage, damage, command, capsys, monkeypatch):
    bag = bags / f"{storage}_{damage}"
    if not bag.exists():
        _damaged(bag, storage, damage)
    monkeypatch.chdir(bags)
    args = [a.format(bag=bag, d=bags) for a in COMMANDS[command]]
    status = main(args)
    err = capsys.readouterr().err
    assert status == 2, err
    assert len(err.strip().splitlines()) == 1, err
    assert f"run `piezo-openloop reindex {bag}`" in err
    assert not (bags / "m.yaml").exists()


@pytest.mark.parametrize("storage", STORAGES)
def test_reindex_makes_the_folder_a_bag_again(tmp_path, storage, capsys):
    bag = _damaged(tmp_path / "bag", storage, "no_metadata")
    with pytest.raises(Exception, match="piezo-openloop reindex"):
        load_run(bag)
    assert main(["reindex", str(bag)]) == 0
    assert (bag / "metadata.yaml").is_file()
    back = load_run(bag)
    np.testing.assert_array_equal(back.displacement, _run().displacement)
    capsys.readouterr()
    assert main(["compare", str(bag), "--baseline", str(bag)]) == 0


def test_a_folder_without_a_bag_is_not_a_bag(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["compare", str(tmp_path / "empty"), "--baseline", str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err
    assert "not a rosbag2 directory" in err and "reindex" not in err
