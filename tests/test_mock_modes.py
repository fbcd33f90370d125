"""The mock's mode tables against pymavlink's own, and against the streamer's.

The mock (``sitl_mock``) and the streamer (``uavchaos.mavlink``) each have their own mode
table. These tests check both against pymavlink (``mavutil.mode_mapping_acm``,
``interpret_px4_mode``, ``px4_map`` and the ``PX4_CUSTOM_*`` constants) and against each
other, so a wrong number on either side fails here rather than being agreed by both.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as M

from sitl_mock import ARDUPILOT, PROFILES, PX4, Flavour, MockAutopilot, MockConfig
from sitl_mock.profiles import EXTERNAL, HOLD, LAND, MISSION, RTL, TAKEOFF
from uavchaos.mavlink import modes as streamer
from uavchaos.mavlink.profiles import PX4_MODES, profile_of

ROOT = Path(__file__).resolve().parents[1]
PX4_NAMES = PX4.modes.names()
ACM_NAMES = ARDUPILOT.modes.names()


def px4_expected(name: str) -> int:
    """``custom_mode`` of a PX4 mode name straight from pymavlink's constants."""
    if name.startswith("AUTO."):
        main = mavutil.PX4_CUSTOM_MAIN_MODE_AUTO
        sub = getattr(mavutil, f"PX4_CUSTOM_SUB_MODE_AUTO_{name[5:]}")
        return main << 16 | sub << 24
    return getattr(mavutil, f"PX4_CUSTOM_MAIN_MODE_{name}") << 16


# ---------------------------------------------------------------------- against pymavlink
def test_the_tables_cover_the_modes_the_mock_flies() -> None:
    for prof in PROFILES.values():
        names = prof.modes.names()
        for mode in (prof.boot_mode, prof.external_mode, prof.hold_mode, prof.land_mode):
            assert mode in names
        assert prof.rtl_mode in names and prof.mission_mode in names
    assert PX4.takeoff.mode == "AUTO.TAKEOFF"
    assert len(PX4_NAMES) == 12 and len(ACM_NAMES) == 11


@pytest.mark.parametrize("name", PX4_NAMES)
def test_px4_encoding_is_pymavlinks(name: str) -> None:
    number = PX4.modes.encode(name)
    assert number == px4_expected(name)
    assert PX4.modes.encode(name.lower()) == number
    # pymavlink's decoder names AUTO sub modes without the "AUTO." prefix (and knows no
    # AUTO.READY); every other mode must decode to the mock's name
    decoded = mavutil.interpret_px4_mode(0, number)
    if name == "AUTO.READY":
        assert number == 4 << 16 | 1 << 24
    else:
        assert decoded == name.removeprefix("AUTO.")
    # px4_map: (base_mode, main_mode, sub_mode) that pymavlink's set_mode_px4 sends
    short = name.removeprefix("AUTO.")
    if short in mavutil.px4_map:
        _base, main, sub = mavutil.px4_map[short]
        assert number == main << 16 | sub << 24
        assert PX4.modes.from_do_set_mode(main, sub) == name


@pytest.mark.parametrize("name", ACM_NAMES)
def test_arducopter_encoding_is_pymavlinks(name: str) -> None:
    number = ARDUPILOT.modes.encode(name)
    assert mavutil.mode_mapping_acm[number] == name
    assert mavutil.mode_mapping_byname(M.MAV_TYPE_QUADROTOR)[name] == number
    assert ARDUPILOT.modes.from_do_set_mode(number, 0) == name


@pytest.mark.parametrize("prof", [PX4, ARDUPILOT], ids=["px4", "ardupilot"])
def test_decode_inverts_encode(prof) -> None:
    for name in prof.modes.names():
        assert prof.modes.decode(prof.modes.encode(name)) == name
    with pytest.raises(KeyError):
        prof.modes.encode("NOT_A_MODE")


def test_decoding_rules() -> None:
    # PX4: the sub mode only counts in AUTO; AUTO without a sub mode is Hold in DO_SET_MODE
    assert PX4.modes.decode(6 << 16 | 5 << 24) == "OFFBOARD"
    assert PX4.modes.decode(4 << 16) is None
    assert PX4.modes.from_do_set_mode(4, 0) == "AUTO.LOITER"
    assert PX4.modes.decode(99 << 16) is None
    assert PX4.modes.from_do_set_mode(float("nan"), 0) is None
    assert ARDUPILOT.modes.decode(12) is None  # not a Copter mode
    assert ARDUPILOT.modes.from_do_set_mode(float("inf"), 0) is None


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_heartbeats_decode_with_pymavlink(flavour: str) -> None:
    """Each mode the mock flies, sent in a real HEARTBEAT, read back by pymavlink's
    ``mode_string_v10`` (what MAVProxy and pymavlink clients show)."""
    ap = MockAutopilot(MockConfig(flavour=flavour, remote=("127.0.0.1", 9)))
    out: list[bytes] = []
    ap._sendto = out.append  # type: ignore[method-assign]
    parser = M.MAVLink(None)
    try:
        for name in ap.profile.modes.names():
            ap.pilot_set_mode(name)
            out.clear()
            assert ap._send_message(M.MAVLINK_MSG_ID_HEARTBEAT, ap.t_start)
            (hb,) = [m for buf in out for m in parser.parse_buffer(buf) or []]
            assert hb.autopilot == ap.profile.mav_autopilot
            assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            assert hb.custom_mode == ap.profile.modes.encode(name)
            shown = mavutil.mode_string_v10(hb)
            if name != "AUTO.READY":  # pymavlink has no name for it
                assert shown == name.removeprefix("AUTO."), name
    finally:
        ap.close()


# ---------------------------------------------------------------------- against the streamer
@pytest.mark.parametrize(
    ("prof", "flavour"),
    [(PX4, streamer.Flavour.PX4), (ARDUPILOT, streamer.Flavour.ARDUPILOT)],
    ids=["px4", "ardupilot"],
)
def test_mock_and_streamer_agree(prof, flavour) -> None:
    mine = prof.modes.numbers
    theirs = {n: streamer.encode_mode(flavour, n) for n in profile_of(flavour).modes.names()}
    assert set(mine) <= set(theirs), "modes the mock flies that the streamer cannot name"
    for name, number in mine.items():
        assert theirs[name] == number, name
        assert streamer.decode_mode(flavour, number) == name
    # and the streamer's own numbers are pymavlink's too
    for name, number in theirs.items():
        if flavour == streamer.Flavour.PX4:
            assert number == px4_expected(name), name
        else:
            assert mavutil.mode_mapping_acm[number] == name, name
    assert streamer.EXTERNAL_MODE[flavour] == prof.external_mode
    assert streamer.HOLD_MODE[flavour] == prof.hold_mode
    assert streamer.LAND_MODE[flavour] == prof.land_mode
    assert streamer.RTL_MODE[flavour] == prof.rtl_mode
    assert streamer.MISSION_MODE[flavour] == prof.mission_mode
    takeoff = streamer.TAKEOFF_MODE[flavour]
    assert takeoff == prof.takeoff.mode or takeoff in (prof.takeoff.allowed_modes or ())
    assert streamer.flavour_of_autopilot(prof.mav_autopilot) == flavour
    assert Flavour(flavour) is prof.flavour


def test_px4_do_set_mode_params_agree() -> None:
    for name in PX4_NAMES:
        main, sub = PX4_MODES.main_sub(name)
        assert PX4.modes.from_do_set_mode(main, sub) == name


# ---------------------------------------------------------------------- profiles
def test_behaviours_come_from_the_profile() -> None:
    assert PX4.behaviour("OFFBOARD") == EXTERNAL and ARDUPILOT.behaviour("GUIDED") == EXTERNAL
    assert PX4.behaviour("AUTO.TAKEOFF") == TAKEOFF
    assert {PX4.behaviour(m) for m in ("AUTO.MISSION", "AUTO.RTL", "AUTO.LAND")} == {
        MISSION,
        RTL,
        LAND,
    }
    assert [ARDUPILOT.behaviour(m) for m in ("AUTO", "RTL", "LAND")] == [MISSION, RTL, LAND]
    for hold in ("POSCTL", "AUTO.LOITER", "MANUAL"):
        assert PX4.behaviour(hold) == HOLD
    for hold in ("LOITER", "STABILIZE", "POSHOLD"):
        assert ARDUPILOT.behaviour(hold) == HOLD


def test_mock_code_does_not_branch_on_the_flavour() -> None:
    """``Flavour.X`` appears in the profiles only: everything else reads the profile."""
    offenders = []
    for path in sorted((ROOT / "sitl_mock").rglob("*.py")):
        if path.name == "profiles.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id == "Flavour"
                and node.attr in ("PX4", "ARDUPILOT")
                and not (path.name == "autopilot.py" and node.attr == "PX4")  # the default
            ):
                offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert offenders == []


# ---------------------------------------------------------------------- independence
def test_sitl_mock_imports_nothing_from_uavchaos() -> None:
    code = (
        "import sys, sitl_mock, sitl_mock.__main__, sitl_mock.handlers; "
        "print([m for m in sys.modules if m == 'uavchaos' or m.startswith('uavchaos.')])"
    )
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=ROOT
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def test_no_uavchaos_import_anywhere_in_the_source() -> None:
    """Also catches imports inside functions, which the subprocess test would miss."""
    found = []
    for path in sorted((ROOT / "sitl_mock").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            found += [f"{path.name}: {n}" for n in names if n.split(".")[0] == "uavchaos"]
    assert found == []
