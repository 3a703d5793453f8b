"""Lab CSV and feedforward CSV: round trips and one-line errors."""

from __future__ import annotations

import numpy as np
import pytest

from piezo_openloop.io import (
    RunData,
    RunDataError,
    lab_csv_channels,
    load_run,
    read_drive_csv,
    read_lab_csv,
    read_reference_csv,
    write_drive_csv,
    write_lab_csv,
    write_reference_csv,
)


def lab_run(n: int = 300, with_optional: bool = True) -> RunData:
    rng = np.random.default_rng(3)
    t = np.arange(n) * 1e-4  # 10 kHz, not exactly representable: canonicalised to ns
    return RunData(
        time=t,
        reference=rng.normal(0, 1e-6, n) if with_optional else None,
        drive_voltage=rng.normal(0, 30, n),
        displacement=rng.normal(0, 1e-6, n),
        temperature=rng.normal(25, 0.5, n) if with_optional else None,
        channel="stack1",
        sample_rate_hz=10_000.0,
        t0_ns=42,
    )


@pytest.mark.parametrize("with_optional", [True, False])
def test_lab_csv_round_trip_bit_for_bit(tmp_path, with_optional):
    run = lab_run(with_optional=with_optional)
    path = tmp_path / "run.csv"
    write_lab_csv(path, run)
    back = load_run(path)
    assert back.identical_to(run)
    assert back.source == str(path)
    header = next(ln for ln in path.read_text().splitlines() if not ln.startswith("#"))
    expected = "time,voltage,displacement" + (",reference,temperature" if with_optional else "")
    assert header == expected


def test_reads_a_hand_written_lab_file(tmp_path):
    path = tmp_path / "lab.csv"
    path.write_text(
        "# measured on rig B\n# sample_rate_hz: 1000\n\n"
        " Time , Displacement,voltage, extra\n"
        "0.000, 1e-9, 0.5, x\n0.001, 2e-9, 1.0, y\n0.002, 3e-9, 1.5, z\n"
    )
    run = read_lab_csv(path)
    assert run.sample_rate_hz == 1000.0
    assert run.channel == "actuator"
    assert run.reference is None and run.temperature is None and run.voltage_command is None
    np.testing.assert_array_equal(run.drive_voltage, [0.5, 1.0, 1.5])
    np.testing.assert_array_equal(run.displacement, [1e-9, 2e-9, 3e-9])
    assert run.voltage is run.drive_voltage


def test_sample_rate_estimated_without_comment(tmp_path):
    path = tmp_path / "lab.csv"
    path.write_text("time,voltage,displacement\n0,0,0\n0.0005,1,1\n0.001,2,2\n")
    assert read_lab_csv(path).sample_rate_hz == 2000.0


BAD_FILES = {
    "empty": ("", r"empty\.csv: empty file"),
    "comments_only": ("# sample_rate_hz: 10\n", "empty file"),
    "no_rows": ("time,voltage,displacement\n", "no data rows"),
    "missing_col": ("time,voltage\n0,1\n", "missing column 'displacement'"),
    "non_numeric": (
        "time,voltage,displacement\n0,1,2\n0.1,abc,2\n",
        r"row 2 \(line 3\), column 'voltage': non-numeric value 'abc'",
    ),
    "nan": (
        "# c\ntime,voltage,displacement\n0,1,2\n0.1,1,nan\n",
        r"row 2 \(line 4\), column 'displacement': nan value",
    ),
    "empty_cell": ("time,voltage,displacement\n0,1,\n", r"row 1 \(line 2\), column 'displacement'"),
    "non_monotonic": (
        "time,voltage,displacement\n0,1,2\n0.2,1,2\n0.1,1,2\n",
        r"row 3 \(line 4\), column 'time': 0.1 s is not after the previous 0.2 s",
    ),
    "repeated_time": ("time,voltage,displacement\n0,1,2\n0,1,2\n", "row 2.*not after"),
    "ragged": ("time,voltage,displacement\n0,1,2\n0.1,1\n", r"row 2 \(line 3\): 2 values for 3"),
    "dup_header": ("time,time,voltage,displacement\n0,0,1,2\n", "column 'time' appears twice"),
    "bad_rate": ("# sample_rate_hz: fast\ntime,voltage,displacement\n0,1,2\n", "sample_rate_hz"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_each_error_is_one_line_naming_file_and_place(tmp_path, case):
    text, pattern = BAD_FILES[case]
    path = tmp_path / f"{case}.csv"
    path.write_text(text)
    with pytest.raises(RunDataError, match=pattern) as err:
        load_run(path)
    message = str(err.value)
    assert "\n" not in message
    assert message.startswith(str(path))


def test_write_refuses_overwrite_missing_signals_and_nan(tmp_path):
    run = lab_run(n=10)
    path = tmp_path / "a.csv"
    write_lab_csv(path, run)
    with pytest.raises(RunDataError, match="exists"):
        write_lab_csv(path, run)
    write_lab_csv(path, run, overwrite=True)
    with pytest.raises(ValueError, match="'voltage'"):
        write_lab_csv(tmp_path / "b.csv", RunData(time=run.time, displacement=run.displacement))
    disp = run.displacement.copy()
    disp[3] = np.nan
    holey = RunData(time=run.time, drive_voltage=run.drive_voltage, displacement=disp)
    with pytest.raises(ValueError, match="drop_missing"):
        write_lab_csv(tmp_path / "c.csv", holey)
    write_lab_csv(tmp_path / "c.csv", holey.drop_missing())
    assert len(read_lab_csv(tmp_path / "c.csv")) == 9


def test_voltage_falls_back_to_voltage_command(tmp_path):
    run = lab_run(n=5)
    cmd = RunData(time=run.time, voltage_command=run.drive_voltage, displacement=run.displacement)
    write_lab_csv(tmp_path / "v.csv", cmd)
    np.testing.assert_array_equal(read_lab_csv(tmp_path / "v.csv").drive_voltage, run.drive_voltage)


def test_reference_and_drive_csv_round_trip(tmp_path):
    t = np.arange(50) / 2000.0
    ref = 1e-6 * np.sin(2 * np.pi * 10 * t)
    volts = 3e6 * ref
    write_reference_csv(tmp_path / "ref.csv", t, ref, sample_rate_hz=2000.0)
    got = read_reference_csv(tmp_path / "ref.csv")
    assert got.sample_rate_hz == 2000.0
    assert got.time.tobytes() == t.tobytes() and got.reference.tobytes() == ref.tobytes()

    write_drive_csv(tmp_path / "drive.csv", t, ref, volts, sample_rate_hz=2000.0, comments=["m"])
    drive = read_drive_csv(tmp_path / "drive.csv")
    assert drive.voltage.tobytes() == volts.tobytes() and drive.time.tobytes() == t.tobytes()
    lines = (tmp_path / "drive.csv").read_text().splitlines()
    assert "time,reference,voltage" in lines and len(lines) == 3 + 1 + 50

    (tmp_path / "bad_ref.csv").write_text("time,ref\n0,1\n")
    with pytest.raises(RunDataError, match="missing column 'reference'"):
        read_reference_csv(tmp_path / "bad_ref.csv")
    with pytest.raises(ValueError, match="time"):
        write_drive_csv(tmp_path / "d2.csv", t[::-1], ref, volts)


def test_csv_channel_selection(tmp_path):
    write_lab_csv(tmp_path / "a.csv", lab_run(n=5))
    assert load_run(tmp_path / "a.csv", channel="stack1").channel == "stack1"
    with pytest.raises(RunDataError, match="channel 'other'"):
        load_run(tmp_path / "a.csv", channel="other")


def test_multi_channel_csv_read_per_channel(tmp_path):
    """time, voltage_<c>, displacement_<c> per channel; own or shared optional columns."""
    path = tmp_path / "gripper.csv"
    path.write_text(
        "# sample_rate_hz: 1000.0\n"
        "time,Voltage_A,displacement_a,voltage_b,displacement_b,reference_b,temperature\n"
        "0.000,1.0,1e-6,2.0,3e-6,4e-6,22.0\n"
        "0.001,1.5,2e-6,2.5,5e-6,6e-6,22.5\n"
    )
    assert lab_csv_channels(path) == ["a", "b"]
    a = load_run(path)  # the first channel by default, as for bags
    b = load_run(path, channel="B")
    assert (a.channel, b.channel) == ("a", "b")
    assert a.drive_voltage.tolist() == [1.0, 1.5] and b.drive_voltage.tolist() == [2.0, 2.5]
    assert a.displacement.tolist() == [1e-6, 2e-6] and b.displacement.tolist() == [3e-6, 5e-6]
    assert a.reference is None and b.reference.tolist() == [4e-6, 6e-6]
    assert a.temperature.tolist() == b.temperature.tolist() == [22.0, 22.5]  # shared
    assert a.sample_rate_hz == 1000.0
    with pytest.raises(RunDataError, match=r"channel 'c' not in file \(it holds a, b\)"):
        load_run(path, channel="c")
    # a single-channel file keeps its columns and its '# channel:'
    write_lab_csv(tmp_path / "one.csv", lab_run(n=5))
    assert lab_csv_channels(tmp_path / "one.csv") == ["stack1"]
