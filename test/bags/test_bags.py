"""Bags: the recorder on live nodes (both storage formats), analyze-bag on synthetic signals
with figures known by hand, every bad input, a long bag with bounded memory, the demo."""
import json
import math
import shutil
import struct
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer

from robust_traj.apps import cli
from robust_traj.bags.analysis import analyze_bag
from robust_traj.bags.typestore import make_typestore

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
TS = make_typestore()
SWAY_T, PLAN_T, SUMMARY_T = ("robust_traj_interfaces/msg/Sway",
                             "robust_traj_interfaces/msg/Plan",
                             "robust_traj_interfaces/msg/MoveSummary")
STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
BASE_NS = 1_700_000_000 * 10**9   # stamps of the synthetic bags


# ------------------------------------------------------------------ synthetic signal
# At 1 kHz: rest for 1 s; a move of T = 2 s (t0 = 1 s, t1 = 3 s) with sway
# s = A sin(2 pi f (t - t0)), f = 1.125 Hz (2.25 periods, so s(t1) = A); then
# s = A exp(-(t - t1) / TAU) for the residual window W = 3 s.  By hand:
#   transient peak = A (at t1: sin(4.5 pi) = 1; the other crests fall between samples);
#   transient RMS: the N = 2001 samples k = 0..2000 of the move have
#     sum sin^2 = N/2 - 1/2 sum_k cos(a k), a = 4.5 pi / 1000, and the Dirichlet sum
#     sum_{k=0}^{N-1} cos(a k) = sin(N a / 2) cos((N - 1) a / 2) / sin(a / 2) = 0
#     because cos(2000 a / 2) = cos(4.5 pi) = 0; so RMS = A / sqrt(2);
#   residual peak = A (at t1);
#   settling to THR: A exp(-x / TAU) <= THR from x = TAU ln(A / THR) = 0.5 ln 20
#     = 1.49787 s, the first sample after it is x = 1.498 s: settling time 1.498 s
#     (THR = 5 mm: 0.5 ln 4 = 0.69315 -> 0.694 s).
A, F, TAU, T_MOVE, W = 0.020, 1.125, 0.5, 2.0, 3.0
STROKE = 0.3


def sway_value(t):
    if t < 1.0:
        return 0.0
    if t <= 3.0:
        return A * math.sin(2 * math.pi * F * (t - 1.0))
    return A * math.exp(-(t - 3.0) / TAU)


def position(t):
    u = min(max((t - 1.0) / T_MOVE, 0.0), 1.0)
    return STROKE * (10 * u**3 - 15 * u**4 + 6 * u**5)


def stamp(ns):
    return TS.types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def header(ns):
    return TS.types["std_msgs/msg/Header"](stamp=stamp(ns), frame_id="")


def sway_raw(ns, s, x):
    msg = TS.types[SWAY_T](header=header(ns), names=["physical", "paper"],
                           values=np.array([s, 0.6 * s]), units=["m", "m"],
                           actuated_position=x)
    return TS.serialize_cdr(msg, SWAY_T)


def summary_raw(start_ns, plan_id="synthetic-1", status="done", execution="plant-1"):
    msg = TS.types[SUMMARY_T](
        header=header(start_ns + int((T_MOVE + W) * 1e9)), plan_id=plan_id,
        execution_id=execution, trajectory_stamp=stamp(0), status=status,
        status_code=0 if status == "done" else -2,
        message="" if status == "done" else "refused: for another joint", plant="crane",
        parameter_names=[], parameter_values=np.array([], float), sway_name="physical",
        sway_unit="m", start_time=0.0, duration=T_MOVE, residual_window=W,
        transient_peak_sway=A, transient_rms_sway=A / math.sqrt(2), residual_peak_sway=A,
        has_prediction=True, predicted_peak_sway=0.018, predicted_residual_sway=0.0005,
        predicted_worst_residual_sway=0.002)
    return TS.serialize_cdr(msg, SUMMARY_T)


def plan_raw(plan_id="synthetic-1"):
    T = TS.types
    req = T["robust_traj_interfaces/msg/MotionRequest"](
        plant="crane", parameter_names=[], parameter_values=np.array([], float),
        uncertain_parameters=[], start_position=0.0, goal_position=STROKE, duration=T_MOVE,
        beta=0.0, gamma=0.0, max_input=0.0, sample_period=0.01, smooth=False,
        sway_measure="physical", method="", shortest=False, range_parameters=[],
        range_half_widths=np.array([], float), residual_tolerance=0.0, max_speed=0.0,
        from_plan_id="", from_time=0.0, start_state_names=[],
        start_state_values=np.array([], float), start_positions=np.array([], float),
        goal_positions=np.array([], float), max_inputs=np.array([], float))
    pts = [T["trajectory_msgs/msg/JointTrajectoryPoint"](
        positions=np.array([position(1.0 + k * 0.01)]), velocities=np.array([0.0]),
        accelerations=np.array([0.0]), effort=np.array([], float),
        time_from_start=T["builtin_interfaces/msg/Duration"](sec=(k * 10) // 1000,
                                                             nanosec=(k * 10 % 1000) * 10**6))
        for k in range(201)]
    traj = T["trajectory_msgs/msg/JointTrajectory"](header=header(BASE_NS), joint_names=["cart"],
                                                    points=pts)
    msg = T[PLAN_T](header=header(BASE_NS), plan_id=plan_id, request=req, resolved=req,
                    trajectory=traj, effort=1.0, cost=1.0, solve_time=0.01,
                    sway_name="physical", sway_unit="m", residual_window=W,
                    predicted_peak_sway=0.018, predicted_rms_sway=0.012,
                    predicted_residual_sway=0.0005, predicted_worst_residual_sway=0.002,
                    perturbation_labels=[], perturbed_residual_sway=np.array([], float))
    return TS.serialize_cdr(msg, PLAN_T)


def write_bag(path, storage="mcap", sway=True, plan=True, summary=True, extra=None,
              bad_sway=0, samples=6500, plan_log_ns=BASE_NS):
    """The synthetic run as a bag; ``extra(writer)`` adds connections and messages."""
    with Writer(path, version=9, storage_plugin=STORAGES[storage]) as w:
        c_plan = w.add_connection("/plans", PLAN_T, typestore=TS) if plan else None
        c_sway = w.add_connection("/sway", SWAY_T, typestore=TS) if sway else None
        c_sum = w.add_connection("/move_summary", SUMMARY_T, typestore=TS) if summary else None
        if plan:
            w.write(c_plan, plan_log_ns, plan_raw())
        for k in range(samples):
            ns = BASE_NS + k * 10**6
            if sway:
                w.write(c_sway, ns + 1000, sway_raw(ns, sway_value(k / 1000), position(k / 1000)))
                if k < bad_sway:  # undeserialisable messages during the rest before the move
                    w.write(c_sway, ns + 2000, b"\x00\x01\x00\x00\x01\x02")
        if summary:
            w.write(c_sum, BASE_NS + 6 * 10**9 + 5000, summary_raw(BASE_NS + 10**9))
        if extra:
            extra(w)
    return path


def check_synthetic(m, settle_time=1.498, rel=1e-12):
    assert m["transient_peak_mm"] == pytest.approx(A * 1e3, rel=rel)
    assert m["transient_rms_mm"] == pytest.approx(A * 1e3 / math.sqrt(2), rel=rel)
    assert m["residual_peak_mm"] == pytest.approx(A * 1e3, rel=rel)
    if settle_time is None:
        assert m["settling_time_s"] is None
    elif settle_time is not False:
        assert m["settling_time_s"] == pytest.approx(settle_time, abs=1e-9)


@pytest.mark.parametrize("storage", list(STORAGES))
def test_synthetic_signal_figures_by_hand(tmp_path, storage):
    bag = write_bag(tmp_path / "bag", storage)
    r = analyze_bag(bag)
    assert len(r["moves"]) == 1
    m = r["moves"][0]
    assert m["source"] == "move_summary" and m["plan_id"] == "synthetic-1"
    assert m["start_s"] == pytest.approx(1.0, abs=1e-9) and m["end_s"] == pytest.approx(3.0,
                                                                                         abs=1e-9)
    assert m["samples_transient"] == 2001 and m["samples_residual"] == 3001
    check_synthetic(m)
    # the plan's predictions and the differences
    assert m["predicted_residual_peak_mm"] == pytest.approx(0.5)
    assert m["predicted_transient_peak_mm"] == pytest.approx(18.0)
    assert m["residual_minus_predicted_mm"] == pytest.approx(19.5)
    # other thresholds and windows, by hand (see above)
    check_synthetic(analyze_bag(bag, settle=0.005)["moves"][0], settle_time=0.694)
    # a 1 s window ends at 20 exp(-2) = 2.7 mm > 1 mm: not settled within it
    check_synthetic(analyze_bag(bag, window=1.0)["moves"][0], settle_time=None)


def test_only_moves_made_in_the_recording_are_reported(tmp_path):
    """A new bag gets the latched summary of a move made before it started, and a
    refusal is a summary too: neither is a move of the recording (both are counted)."""
    def earlier_and_refused(w):
        c = w.add_connection("/move_summary", SUMMARY_T, typestore=TS)
        w.write(c, BASE_NS + 100, summary_raw(BASE_NS - 40 * 10**9, "earlier-1",
                                              execution="plant-0"))
        w.write(c, BASE_NS + 2 * 10**9, summary_raw(BASE_NS + 10**9, "wrong-plant",
                                                    status="refused", execution="plant-2"))
        w.write(c, BASE_NS + 6 * 10**9 + 5000, summary_raw(BASE_NS + 10**9))
    r = analyze_bag(write_bag(tmp_path / "bag", summary=False, extra=earlier_and_refused))
    assert [m["plan_id"] for m in r["moves"]] == ["synthetic-1"]
    assert r["earlier_summaries"] == 1 and r["refused_summaries"] == 1
    check_synthetic(r["moves"][0])
    assert r["span_s"] == pytest.approx(6.499, abs=1e-9)


def test_synthetic_moves_found_without_summary(tmp_path):
    bag = write_bag(tmp_path / "bag")
    # from the Plan and the motion of the actuated coordinate
    (m,) = analyze_bag(bag, topics=["/sway", "/plans"])["moves"]
    assert m["source"] == "plan+motion" and m["plan_id"] == "synthetic-1"
    assert abs(m["start_s"] - 1.0) < 3e-3 and m["duration_s"] == pytest.approx(2.0)
    # the start is estimated from the plan's early positions (within 3 ms): a sample off
    check_synthetic(m, settle_time=False, rel=5e-3)
    assert m["settling_time_s"] == pytest.approx(1.498, abs=4e-3)
    assert m["predicted_residual_peak_mm"] == pytest.approx(0.5)
    # from the motion alone: the move is where the cart moves by more than 1e-5 m
    (m,) = analyze_bag(bag, topics=["sway"])["moves"]
    assert m["source"] == "motion" and m["plan_id"] == ""
    assert abs(m["start_s"] - 1.0) < 0.04 and abs(m["end_s"] - 3.0) < 0.04
    assert m["residual_window_s"] == pytest.approx(3.0)
    assert m["residual_peak_mm"] == pytest.approx(A * 1e3, rel=1e-12)
    assert m["transient_peak_mm"] == pytest.approx(A * 1e3, rel=1e-3)
    assert m["transient_rms_mm"] == pytest.approx(A * 1e3 / math.sqrt(2), rel=0.02)
    assert "predicted_residual_peak_mm" not in m


def test_plan_recorded_just_after_its_motion_started_still_matches(tmp_path):
    """The planner publishes a Plan just after its response; a trajectory executed at
    once moves before the Plan is recorded.  Logged 20 ms after the motion started it
    still matches; logged 1.5 s after (beyond PLAN_LAG) it does not."""
    late = write_bag(tmp_path / "late", plan_log_ns=BASE_NS + 1_020_000_000)
    (m,) = analyze_bag(late, topics=["/sway", "/plans"])["moves"]
    assert m["source"] == "plan+motion" and m["plan_id"] == "synthetic-1"
    assert m["duration_s"] == pytest.approx(2.0)
    too_late = write_bag(tmp_path / "too_late", plan_log_ns=BASE_NS + 2_500_000_000)
    (m,) = analyze_bag(too_late, topics=["/sway", "/plans"])["moves"]
    assert m["source"] == "motion" and m["plan_id"] == ""


def test_cli_json_text_and_plot(tmp_path, capsys):
    bag = write_bag(tmp_path / "bag")
    png = tmp_path / "sway.png"
    assert cli.main(["analyze-bag", str(bag), "--json", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    (m,) = out["moves"]
    for key in ("start_s", "end_s", "transient_peak_mm", "transient_rms_mm",
                "residual_peak_mm", "settling_time_s", "predicted_residual_peak_mm"):
        assert key in m, key
    assert png.stat().st_size > 10_000
    assert cli.main(["analyze-bag", str(bag)]) == 0
    text = capsys.readouterr().out
    assert "synthetic-1" in text and "20.0000" in text  # residual peak, mm


def _extra_topics(w):
    """Topics the analysis does not need: a standard type and an unknown one."""
    c = w.add_connection("/chatter", "std_msgs/msg/String", typestore=TS)
    for k in range(5):
        w.write(c, BASE_NS + k, TS.serialize_cdr(TS.types["std_msgs/msg/String"](data="hi"),
                                                 "std_msgs/msg/String"))
    c = w.add_connection("/odd", "acme_msgs/msg/Thing", msgdef="float64 x",
                         rihs01="RIHS01_" + "0" * 64)
    w.write(c, BASE_NS + 7, b"\x00\x01\x00\x00" + struct.pack("<d", 1.0))


def test_other_topics_ignored_and_bad_messages_skipped(tmp_path, capsys):
    bag = write_bag(tmp_path / "bag", extra=_extra_topics, bad_sway=3)
    r = analyze_bag(bag)
    assert r["skipped_messages"] == 3 and r["skipped_by_topic"] == {"/sway": 3}
    assert "deserialize" in r["skipped_examples"][0]["error"]
    check_synthetic(r["moves"][0])
    assert cli.main(["analyze-bag", str(bag)]) == 0
    cap = capsys.readouterr()
    assert "skipped 3 bad message(s)" in cap.out and "skipped 3" in cap.err


# ------------------------------------------------------------------ bad input
def _bad_cases(tmp):
    good = write_bag(tmp / "good")
    cases = {}
    cases["missing path"] = (tmp / "nope", "no such file")
    (tmp / "notes.txt").write_text("not a bag\n")
    cases["text file"] = (tmp / "notes.txt", "not a ROS 2 bag")
    (tmp / "folder").mkdir()
    cases["folder without metadata"] = (tmp / "folder", "without metadata.yaml")
    trunc = tmp / "truncated"
    shutil.copytree(good, trunc)
    f = next(trunc.glob("*.mcap"))
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    cases["truncated mcap"] = (trunc, "cannot read the bag")
    cases["truncated mcap file"] = (f, "cannot read the bag")
    db = write_bag(tmp / "db", "sqlite3")
    f = next(db.glob("*.db3"))
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 3])
    cases["truncated sqlite3"] = (db, "corrupt")
    meta = tmp / "badmeta"
    shutil.copytree(good, meta)
    (meta / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
    cases["corrupt metadata"] = (meta, "cannot read the bag")
    cases["empty bag"] = (write_bag(tmp / "empty", samples=0, plan=False, summary=False),
                          "empty")
    with Writer(tmp / "nothing", version=9, storage_plugin=StoragePlugin.MCAP):
        pass
    cases["bag without topics"] = (tmp / "nothing", "empty")

    def joint_states_only(w):
        c = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=TS)
        js = TS.types["sensor_msgs/msg/JointState"](header=header(BASE_NS), name=["cart"],
                                                    position=np.zeros(1), velocity=np.zeros(1),
                                                    effort=np.zeros(0))
        w.write(c, BASE_NS, TS.serialize_cdr(js, "sensor_msgs/msg/JointState"))
    cases["no sway topic"] = (write_bag(tmp / "js", sway=False, plan=False, summary=False,
                                        extra=joint_states_only), "no robust_traj_interfaces")

    def unknown_sway(w):
        c = w.add_connection("/sway", "acme_msgs/msg/Sway", msgdef="float64 value",
                             rihs01="RIHS01_" + "1" * 64)
        w.write(c, BASE_NS, b"\x00\x01\x00\x00" + struct.pack("<d", 1.0))
    cases["unknown type on /sway"] = (write_bag(tmp / "unknown", sway=False, plan=False,
                                                summary=False, extra=unknown_sway),
                                      "has type acme_msgs/msg/Sway")

    def old_sway(w):  # the right type name with a definition that lacks fields
        c = w.add_connection("/sway", SWAY_T, msgdef="std_msgs/Header header\nfloat64 value",
                             rihs01="RIHS01_" + "2" * 64)
        w.write(c, BASE_NS, b"\x00\x01\x00\x00" + b"\x00" * 24)
    cases["sway lacking fields"] = (write_bag(tmp / "old", sway=False, plan=False,
                                              summary=False, extra=old_sway), "lacks the field")

    def all_bad(w):
        c = w.add_connection("/sway", SWAY_T, typestore=TS)
        for k in range(3):
            w.write(c, BASE_NS + k, b"\x00\x01\x00\x00\x01")
    cases["only bad messages"] = (write_bag(tmp / "allbad", sway=False, plan=False,
                                            summary=False, extra=all_bad), "no readable message")
    return good, cases


@pytest.fixture(scope="module")
def bad_bags(tmp_path_factory):
    return _bad_cases(tmp_path_factory.mktemp("bad"))


BAD_NAMES = ["missing path", "text file", "folder without metadata", "truncated mcap",
             "truncated mcap file", "truncated sqlite3", "corrupt metadata", "empty bag",
             "bag without topics", "no sway topic", "unknown type on /sway",
             "sway lacking fields", "only bad messages"]


@pytest.mark.parametrize("name", BAD_NAMES)
def test_bad_input_exit_2(bad_bags, capsys, name):
    _, cases = bad_bags
    path, words = cases[name]
    assert cli.main(["analyze-bag", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("robust-traj: error: ") and words in err, err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("topics,words", [(["/nope"], "not in the bag"),
                                          (["/sway", "/odd"], "cannot use")])
def test_bad_topics_exit_2(tmp_path, capsys, topics, words):
    bag = write_bag(tmp_path / "bag", extra=_extra_topics)
    assert cli.main(["analyze-bag", str(bag), "--topics", *topics]) == 2
    assert words in capsys.readouterr().err


def test_bad_input_console_script_has_no_traceback(bad_bags):
    """The installed command, as a user runs it, on a truncated bag and on a text file."""
    _, cases = bad_bags
    for name in ("truncated mcap", "text file", "unknown type on /sway"):
        p = subprocess.run([str(BIN / "robust-traj"), "analyze-bag", str(cases[name][0])],
                           capture_output=True, text=True, timeout=60)
        assert p.returncode == 2, p.stderr
        assert "Traceback" not in p.stderr and cases[name][1] in p.stderr


# ------------------------------------------------------------------ long bag
def _write_long(path, moves):
    """``moves`` repetitions of the 5 s synthetic move (1 s rest is dropped: 2 s move +
    3 s window = 5000 samples each), with a MoveSummary each.  The serialized samples of
    one period are patched with their stamps (CDR: sec, nanosec at bytes 4..12)."""
    period = [bytearray(sway_raw(0, sway_value(1.0 + k / 1000), position(1.0 + k / 1000)))
              for k in range(5000)]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/sway", SWAY_T, typestore=TS)
        cs = w.add_connection("/move_summary", SUMMARY_T, typestore=TS)
        for j in range(moves):
            for k, raw in enumerate(period):
                ns = BASE_NS + (j * 5000 + k) * 10**6
                struct.pack_into("<iI", raw, 4, ns // 10**9, ns % 10**9)
                w.write(c, ns, bytes(raw))
            start = BASE_NS + j * 5000 * 10**6
            w.write(cs, start + 5 * 10**9 + 1, summary_raw(start, f"m{j}"))
    return path


@pytest.mark.slow  # 200,000 messages written and analysed: 27 s on the shared 2 cores
def test_long_bag_bounded_memory(tmp_path):
    """200,000 sway messages (40 moves): every move's figures as by hand, and the
    analysis' peak traced memory bounded: under 16 MB (the bag is ~30 MB) and within 1.3x
    of the peak for a bag ten times shorter."""
    long_bag = _write_long(tmp_path / "long", 40)
    short_bag = _write_long(tmp_path / "short", 4)
    size = sum(f.stat().st_size for f in long_bag.iterdir())
    peaks = {}
    for name, bag in (("short", short_bag), ("long", long_bag)):
        tracemalloc.start()
        r = analyze_bag(bag)
        peaks[name] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        if name == "long":
            assert r["samples"] == 200_000 and len(r["moves"]) == 40
            for m in r["moves"]:
                check_synthetic(m)
    print(f"long bag: {size / 1e6:.1f} MB, 200000 sway messages; tracemalloc peak "
          f"{peaks['long'] / 1e6:.2f} MB (short bag of 20000: {peaks['short'] / 1e6:.2f} MB)")
    assert size > 25e6
    assert peaks["long"] < 16e6
    assert peaks["long"] < 1.3 * peaks["short"]


