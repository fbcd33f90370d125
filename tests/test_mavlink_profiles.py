"""The streamer's flavour profiles (uavchaos.mavlink.profiles): mode tables against
pymavlink's own, the roles' modes in the tables, parameter scales, and no ``Flavour.X``
branches outside the profile module."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as M

from uavchaos.mavlink import modes
from uavchaos.mavlink.profiles import (
    ARDUPILOT,
    DEFAULT_PROFILE,
    PROFILES,
    PX4,
    PX4_MODES,
    AutopilotProfile,
    Flavour,
    profile_for_autopilot,
    profile_of,
)
from uavchaos.mavlink.vehicle import decode_param_value

ROOT = Path(__file__).resolve().parents[1]
IDS = [p.flavour.value for p in PROFILES.values()]


def px4_expected(name: str) -> int:
    if name.startswith("AUTO."):
        sub = getattr(mavutil, f"PX4_CUSTOM_SUB_MODE_AUTO_{name[5:]}")
        return mavutil.PX4_CUSTOM_MAIN_MODE_AUTO << 16 | sub << 24
    return getattr(mavutil, f"PX4_CUSTOM_MAIN_MODE_{name}") << 16


def test_every_flavour_has_a_profile() -> None:
    assert set(PROFILES) == set(Flavour)
    for flavour, prof in PROFILES.items():
        assert prof.flavour is flavour and profile_of(flavour.value) is prof
        assert profile_for_autopilot(prof.mav_autopilot) is prof
    assert profile_of(None) is DEFAULT_PROFILE is PX4
    assert profile_for_autopilot(M.MAV_AUTOPILOT_GENERIC) is None


@pytest.mark.parametrize("prof", PROFILES.values(), ids=IDS)
def test_the_roles_modes_are_in_the_table(prof: AutopilotProfile) -> None:
    names = prof.modes.names()
    roles = (prof.external_mode, prof.hold_mode, prof.land_mode, prof.rtl_mode)
    for mode in (*roles, prof.mission_mode, prof.takeoff.mode, *prof.mission_end_modes):
        assert mode in names
    for mode in (prof.takeoff.mode_first, prof.takeoff.ends_in):
        assert mode is None or mode in names
    assert prof.mission_flight_modes <= set(names)


@pytest.mark.parametrize("name", PX4.modes.names())
def test_px4_table_is_pymavlinks(name: str) -> None:
    number = PX4.modes.encode(name)
    assert number == px4_expected(name)
    assert PX4.modes.decode(number) == name
    assert PX4.modes.encode(name.lower()) == number
    main, sub = PX4_MODES.main_sub(name)
    assert PX4.modes.set_mode_params(name) == (float(main), float(sub))
    assert number == main << 16 | sub << 24
    if name != "AUTO.READY":  # pymavlink has no name for it
        assert mavutil.interpret_px4_mode(0, number) == name.removeprefix("AUTO.")
    short = name.removeprefix("AUTO.")
    if short in mavutil.px4_map:  # what pymavlink's set_mode_px4 sends
        _base, pm_main, pm_sub = mavutil.px4_map[short]
        assert (main, sub) == (pm_main, pm_sub)


@pytest.mark.parametrize("name", ARDUPILOT.modes.names())
def test_arducopter_table_is_pymavlinks(name: str) -> None:
    number = ARDUPILOT.modes.encode(name)
    assert mavutil.mode_mapping_acm[number] == name
    assert mavutil.mode_mapping_byname(M.MAV_TYPE_QUADROTOR)[name] == number
    assert ARDUPILOT.modes.decode(number) == name
    assert ARDUPILOT.modes.set_mode_params(name) == (float(number),)


def test_decoding_rules_are_the_old_ones() -> None:
    # PX4: the sub mode only counts in AUTO; unknown numbers name themselves
    assert PX4.modes.decode(6 << 16 | 5 << 24) == "OFFBOARD"
    assert PX4.modes.decode(4 << 16) == f"UNKNOWN({4 << 16})"
    assert PX4.modes.decode(99 << 16) == f"UNKNOWN({99 << 16})"
    assert ARDUPILOT.modes.decode(12) == "UNKNOWN(12)"
    for prof in PROFILES.values():
        with pytest.raises(KeyError):
            prof.modes.encode("NOT_A_MODE")
    with pytest.raises(KeyError):
        PX4.modes.encode("AUTO")  # PX4's AUTO needs a sub mode


def test_modes_module_is_the_profiles_view() -> None:
    for flavour, prof in PROFILES.items():
        for name in prof.modes.names():
            assert modes.decode_mode(flavour, modes.encode_mode(flavour, name)) == name
        assert modes.EXTERNAL_MODE[flavour] == prof.external_mode
        assert modes.HOLD_MODE[flavour] == prof.hold_mode
        assert modes.LAND_MODE[flavour] == prof.land_mode
        assert modes.RTL_MODE[flavour] == prof.rtl_mode
        assert modes.MISSION_MODE[flavour] == prof.mission_mode
        assert modes.TAKEOFF_MODE[flavour] == prof.takeoff.mode
        assert modes.flavour_of_autopilot(prof.mav_autopilot) is flavour


def test_the_profiles_hold_the_documented_values() -> None:
    """The values the streamer used to hard-code (behaviour unchanged)."""
    assert (PX4.external_mode, ARDUPILOT.external_mode) == ("OFFBOARD", "GUIDED")
    assert (PX4.hold_mode, ARDUPILOT.hold_mode) == ("AUTO.LOITER", "LOITER")
    assert (PX4.takeoff.mode_first, ARDUPILOT.takeoff.mode_first) == (None, "GUIDED")
    assert (PX4.takeoff.ends_in, ARDUPILOT.takeoff.ends_in) == ("AUTO.LOITER", None)
    assert PX4.takeoff.altitude_amsl and not ARDUPILOT.takeoff.altitude_amsl
    assert (PX4.mission_first_item, ARDUPILOT.mission_first_item) == (0, 1)
    assert PX4.mission_flight_modes == {"AUTO.MISSION", "AUTO.LAND", "AUTO.RTL", "AUTO.LOITER"}
    assert ARDUPILOT.mission_flight_modes == {"AUTO", "LAND", "RTL"}
    assert [p.name for p in PX4.limit_params] == ["MPC_ACC_HOR", "MPC_XY_VEL_MAX", "MPC_JERK_AUTO"]
    assert [p.name for p in ARDUPILOT.limit_params] == ["WPNAV_ACCEL", "WPNAV_SPEED", "PSC_JERK_XY"]
    assert ARDUPILOT.acceptance_radius.to_si(200.0) == pytest.approx(2.0)
    assert PX4.acceptance_radius.to_si(2.0) == 2.0


@pytest.mark.parametrize("prof", PROFILES.values(), ids=IDS)
def test_scales_follow_the_units(prof: AutopilotProfile) -> None:
    scale = {"m": 1.0, "m/s": 1.0, "m/s^2": 1.0, "m/s^3": 1.0}
    scale |= {"cm": 0.01, "cm/s": 0.01, "cm/s^2": 0.01}
    params = (*prof.limit_params, prof.cruise_speed, prof.acceptance_radius)
    for p in params:
        assert p.scale == scale[p.unit], p


def test_param_encoding_comes_from_the_profile() -> None:
    import struct

    as_float = struct.unpack("<f", struct.pack("<i", 5))[0]  # INT32 5, bytes copied
    assert decode_param_value(as_float, M.MAV_PARAM_TYPE_INT32, PX4.param_bytewise) == 5.0
    assert decode_param_value(5.0, M.MAV_PARAM_TYPE_INT32, ARDUPILOT.param_bytewise) == 5.0


def test_no_flavour_branches_outside_the_profiles() -> None:
    """``Flavour.PX4`` / ``Flavour.ARDUPILOT`` and comparisons with ``"px4"`` /
    ``"ardupilot"`` appear in uavchaos/mavlink/profiles.py only: the streamer, mission
    upload, vehicle and limits read the profile."""
    offenders = []
    paths = [*sorted((ROOT / "uavchaos").rglob("*.py")), *sorted((ROOT / "service").rglob("*.py"))]
    for path in paths:
        if path == ROOT / "uavchaos" / "mavlink" / "profiles.py":
            continue
        if path == ROOT / "uavchaos" / "bench" / "flight.py":
            continue  # picks the mock's cascade gains (sitl_mock's flavours, not these)
        for node in ast.walk(ast.parse(path.read_text())):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id == "Flavour"
                and node.attr in Flavour.__members__
            ):
                offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
            if isinstance(node, ast.Compare):
                consts = [node.left, *node.comparators]
                if any(
                    isinstance(c, ast.Constant) and c.value in {f.value for f in Flavour}
                    for c in consts
                ):
                    offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert offenders == []
