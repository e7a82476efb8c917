"""EN 12464-1:2021 requirements: the activity table, immediate surroundings, room surfaces.

Each `Activity` holds the requirements the standard's schedule gives for one task area:
maintained illuminance Ē_m (lx), illuminance uniformity U0 = E_min/Ē, the unified glare
rating limit UGR_L and the minimum colour rendering index Ra, with Ē_z (cylindrical, lx)
where the 2021 edition lists one. The values below are the widely published figures of
the EN 12464-1 schedules (offices, education, circulation, general areas, industry); they
are kept in one table so a project can check them against its copy of the standard and
override them (`Activity(...)` with its own numbers).

Immediate surroundings (a band of at least 0.5 m round the task area) get Ē_m from
`surrounding_requirement_lx` (EN 12464-1:2021 Table 1 / 2011 Table 1) and U0 ≥ 0.40;
the background (a band of at least 3 m, or the rest of the room) Ē_m ≥ ⅓ of the
surroundings' and U0 ≥ 0.10. Room surfaces ("lighting of surfaces"): walls Ē_m ≥ 50 lx and
ceilings ≥ 30 lx with U0 ≥ 0.10 in general, in offices and education walls ≥ 75 lx and
ceilings ≥ 50 lx. These minimums and the schedule rows are transcribed, not derived: a
project that must cite its edition checks them there (every figure is a field of the row).
"""

from __future__ import annotations

from dataclasses import dataclass


class UnknownActivity(KeyError):
    """An activity name the table does not know; the message lists close names."""

    def __str__(self):
        return str(self.args[0])


@dataclass(frozen=True)
class Activity:
    """One row of the schedule: requirements for a task area (lx, ratios)."""

    key: str
    title: str
    em_lx: float          # maintained illuminance Ē_m required on the task area
    u0: float             # minimum uniformity E_min / Ē
    ugr_l: float          # UGR limit (the rating must not exceed it)
    ra: int               # minimum colour rendering index
    ez_lx: float | None = None      # cylindrical illuminance Ē_z where the 2021 edition gives one
    wall_lx: float = 50.0           # room surfaces (see module docstring)
    ceiling_lx: float = 30.0

    def to_dict(self) -> dict:
        return {"key": self.key, "title": self.title, "em_lx": self.em_lx, "u0": self.u0,
                "ugr_l": self.ugr_l, "ra": self.ra, "ez_lx": self.ez_lx,
                "wall_lx": self.wall_lx, "ceiling_lx": self.ceiling_lx}


_OFFICE = dict(wall_lx=75.0, ceiling_lx=50.0)
ACTIVITIES = {a.key: a for a in [
    # offices
    Activity("office.filing", "Offices: filing, copying", 300, 0.40, 19, 80, 100, **_OFFICE),
    Activity("office.writing", "Offices: writing, typing, reading, data processing", 500, 0.60, 19, 80, 150,
             **_OFFICE),
    Activity("office.technical_drawing", "Offices: technical drawing", 750, 0.70, 16, 80, 150, **_OFFICE),
    Activity("office.cad", "Offices: CAD work stations", 500, 0.60, 19, 80, 150, **_OFFICE),
    Activity("office.meeting", "Offices: conference and meeting rooms", 500, 0.60, 19, 80, 150, **_OFFICE),
    Activity("office.reception", "Offices: reception desk", 300, 0.60, 22, 80, 100, **_OFFICE),
    Activity("office.archives", "Offices: archives", 200, 0.40, 25, 80, 50, **_OFFICE),
    # education
    Activity("education.classroom", "Educational buildings: classrooms, tutorial rooms", 500, 0.60, 19, 80, 150,
             **_OFFICE),
    Activity("education.adult", "Educational buildings: classrooms for evening classes and adult education",
             500, 0.60, 19, 80, 150, **_OFFICE),
    Activity("education.lecture_hall", "Educational buildings: auditorium, lecture halls", 500, 0.60, 19, 80,
             150, **_OFFICE),
    Activity("education.board", "Educational buildings: black, green and white boards (vertical)", 500,
             0.70, 19, 80, None, **_OFFICE),
    Activity("education.library_reading", "Educational buildings: library, reading areas", 500, 0.60, 19, 80,
             150, **_OFFICE),
    # circulation and general areas
    Activity("circulation.corridor", "Circulation areas: corridors and circulation areas", 100, 0.40, 28, 40, 50),
    Activity("circulation.stairs", "Circulation areas: stairs, escalators, travelators", 100, 0.40, 25, 40, 50),
    Activity("circulation.lift", "Circulation areas: elevators, lifts", 100, 0.40, 25, 40, 50),
    Activity("general.canteen", "Rest, sanitation and first aid rooms: canteens, pantries", 200, 0.40, 22, 80, 75),
    Activity("general.rest_room", "Rest, sanitation and first aid rooms: rest rooms", 100, 0.40, 22, 80, 50),
    Activity("general.toilets", "Rest, sanitation and first aid rooms: cloakrooms, washrooms, toilets", 200,
             0.40, 25, 80, 50),
    Activity("general.store", "Storage rooms, cold stores: store and stockrooms", 100, 0.40, 25, 60, None),
    # industry
    Activity("industry.assembly_rough", "Industrial activities: rough assembly", 300, 0.60, 25, 80, None),
    Activity("industry.assembly_medium", "Industrial activities: medium assembly", 500, 0.60, 22, 80, None),
    Activity("industry.assembly_fine", "Industrial activities: fine assembly", 750, 0.70, 19, 80, None),
    Activity("industry.assembly_precision", "Industrial activities: precision assembly", 1000, 0.70, 16, 80, None),
]}


def activity(key: str) -> Activity:
    """The table row `key` (e.g. "office.writing"); UnknownActivity names close keys."""
    if isinstance(key, Activity):
        return key
    try:
        return ACTIVITIES[key]
    except KeyError:
        import difflib
        close = difflib.get_close_matches(str(key), list(ACTIVITIES), n=3, cutoff=0.4)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        raise UnknownActivity(f"activity {key!r} is not in the EN 12464-1 table (known: "
                              f"{', '.join(sorted(ACTIVITIES))}){hint}") from None


#: EN 12464-1 Table 1: task Ē_m (lx) → immediate surroundings Ē_m (lx); at or below 200 lx
#: the surroundings need the task's own value
_SURROUNDING = ((750.0, 500.0), (500.0, 300.0), (300.0, 200.0))
SURROUNDING_U0 = 0.40
BACKGROUND_FRACTION = 1.0 / 3.0     # background Ē_m ≥ ⅓ of the immediate surroundings'
BACKGROUND_U0 = 0.10
SURFACE_U0 = 0.10                   # walls and ceiling


def surrounding_requirement_lx(task_em_lx: float) -> float:
    """Ē_m required on the immediate surroundings of a task area needing `task_em_lx`."""
    for task, surround in _SURROUNDING:
        if task_em_lx >= task:
            return surround
    return float(task_em_lx)
