"""EN 12464-1:2021 requirements: the activity table, immediate surroundings, room surfaces.

Each `Activity` holds the requirements the standard's schedule (its chapter 7 tables)
gives for one task area: maintained illuminance Ē_m (lx) — "required", and "modified"
(the value context factors may raise it to) where known — illuminance uniformity
U0 = E_min/Ē, the unified glare rating limit UGR_L, the minimum colour rendering index Ra,
the cylindrical illuminance Ē_m,z (lx) and the room surfaces' minimums Ē_m,wall and
Ē_m,ceiling (lx; U0 ≥ 0.10 on both), which the 2021 edition gives per row.

SOURCES. The text of EN 12464-1:2021 is not available to this project (a paid standard;
not in the reference corpora searched), so no row is checked against the standard itself.
Each row names what it was checked against (`source`):

* "PIL": the offices table as Performance in Lighting publishes it
  (performanceinlighting.com/ww/us/en-12464-1, a luminaire maker's summary of the 2021
  edition): its column layout (Ē_m required / modified, U0, Ra, R_UGL, Ē_m,z, Ē_m,wall,
  Ē_m,ceiling) and the filing row's Ē_m 300 / 500 lx, U0 0.40, Ra 80 — the rest of its
  table was not retrievable;
* "PP": the EN 12464-1:2021 rows transcribed in ProtectionPro's room-lighting data (a
  third-party design tool's table of Ē_m, U0, UGR, Ra, Ē_z, wall and ceiling targets);
* "2011": no 2021 source found; the value is the 2011 edition's as widely published
  (e.g. the SLL Code for Lighting's tables) — **unverified** for 2021.

Rows agree with their sources in every figure listed; where a source gave a different
figure from the earlier transcription here (2021's per-row wall and ceiling minimums,
which replaced the blanket 75 / 50 lx of offices and 50 / 30 lx elsewhere; Ē_z of archives
and toilets; Ra of store rooms), the source's figure is used. `verified` is False for
"2011" rows. Override any figure with your own `Activity(...)` — and cite your copy.

Immediate surroundings (a band of at least 0.5 m round the task area) get Ē_m from
`surrounding_requirement_lx` (EN 12464-1 Table 1, unchanged since 2011 in the sources
above: 750 → 500, 500 → 300, 300 → 200, ≤ 200 → the task's value) and U0 ≥ 0.40; the
background (a band of at least 3 m, or the rest of the room) Ē_m ≥ ⅓ of the
surroundings' and U0 ≥ 0.10.
"""

from __future__ import annotations

from dataclasses import dataclass


class UnknownActivity(KeyError):
    """An activity name the table does not know; the message lists close names."""

    def __str__(self):
        return str(self.args[0])


@dataclass(frozen=True)
class Activity:
    """One row of the schedule: requirements for a task area (lx, ratios); see the module
    docstring for `source`."""

    key: str
    title: str
    em_lx: float  # maintained illuminance Ē_m required on the task area
    u0: float  # minimum uniformity E_min / Ē
    ugr_l: float  # UGR limit (the rating must not exceed it)
    ra: int  # minimum colour rendering index
    ez_lx: float | None = None  # cylindrical illuminance Ē_m,z
    wall_lx: float = 50.0  # Ē_m,wall (U0 ≥ 0.10)
    ceiling_lx: float = 30.0  # Ē_m,ceiling (U0 ≥ 0.10)
    em_modified_lx: float | None = None  # the "modified" Ē_m, where a source gives it
    source: str = "2011"  # "PIL", "PP" or "2011" (module docstring)

    @property
    def verified(self) -> bool:
        """True when a source for the 2021 edition was found for this row."""
        return self.source != "2011"

    def to_dict(self) -> dict:
        return {
            "key": self.key,
            "title": self.title,
            "em_lx": self.em_lx,
            "u0": self.u0,
            "ugr_l": self.ugr_l,
            "ra": self.ra,
            "ez_lx": self.ez_lx,
            "wall_lx": self.wall_lx,
            "ceiling_lx": self.ceiling_lx,
            "em_modified_lx": self.em_modified_lx,
            "source": self.source,
            "verified": self.verified,
        }


A = Activity
ACTIVITIES = {
    a.key: a
    for a in [
        # offices
        A(
            "office.filing",
            "Offices: filing, copying",
            300,
            0.40,
            19,
            80,
            100,
            100,
            75,
            em_modified_lx=500,
            source="PIL",
        ),  # PIL: 300 / 500, 0.40, 80; PP: the rest
        A(
            "office.writing",
            "Offices: writing, typing, reading, data processing",
            500,
            0.60,
            19,
            80,
            150,
            150,
            100,
            em_modified_lx=1000,
            source="PP",
        ),  # modified 1000: a third transcription
        A(
            "office.technical_drawing",
            "Offices: technical drawing",
            750,
            0.70,
            16,
            80,
            150,
            150,
            100,
            source="PP",
        ),
        A(
            "office.cad",
            "Offices: CAD work stations",
            500,
            0.60,
            19,
            80,
            150,
            150,
            100,
            source="PP",
        ),
        A(
            "office.meeting",
            "Offices: conference and meeting rooms",
            500,
            0.60,
            19,
            80,
            150,
            150,
            100,
            source="PP",
        ),
        A(
            "office.reception",
            "Offices: reception desk",
            300,
            0.60,
            22,
            80,
            100,
            100,
            75,
            source="PP",
        ),
        A("office.archives", "Offices: archives", 200, 0.40, 25, 80, 75, 75, 50, source="PP"),
        # education
        A(
            "education.classroom",
            "Educational buildings: classrooms, tutorial rooms",
            500,
            0.60,
            19,
            80,
            150,
            150,
            100,
            source="PP",
        ),
        A(
            "education.adult",
            "Educational buildings: classrooms for evening classes and adult education",
            500,
            0.60,
            19,
            80,
            150,
            75,
            50,
        ),
        A(
            "education.lecture_hall",
            "Educational buildings: auditorium, lecture halls",
            500,
            0.60,
            19,
            80,
            150,
            75,
            50,
        ),
        A(
            "education.board",
            "Educational buildings: black, green and white boards (vertical)",
            500,
            0.70,
            19,
            80,
            None,
            75,
            50,
        ),
        A(
            "education.library_reading",
            "Educational buildings: library, reading areas",
            500,
            0.60,
            19,
            80,
            150,
            75,
            50,
        ),
        # circulation and general areas
        A(
            "circulation.corridor",
            "Circulation areas: corridors and circulation areas",
            100,
            0.40,
            28,
            40,
            50,
            50,
            30,
            source="PP",
        ),
        A(
            "circulation.stairs",
            "Circulation areas: stairs, escalators, travelators",
            100,
            0.40,
            25,
            40,
            50,
            50,
            30,
            source="PP",
        ),
        A("circulation.lift", "Circulation areas: elevators, lifts", 100, 0.40, 25, 40, 50),
        A(
            "general.canteen",
            "Rest, sanitation and first aid rooms: canteens, pantries",
            200,
            0.40,
            22,
            80,
            75,
            75,
            50,
            source="PP",
        ),
        A(
            "general.rest_room",
            "Rest, sanitation and first aid rooms: rest rooms",
            100,
            0.40,
            22,
            80,
            50,
        ),
        A(
            "general.toilets",
            "Rest, sanitation and first aid rooms: cloakrooms, washrooms, toilets",
            200,
            0.40,
            25,
            80,
            75,
            75,
            50,
            source="PP",
        ),
        A(
            "general.store",
            "Storage rooms, cold stores: store and stockrooms",
            100,
            0.40,
            25,
            80,
            50,
            50,
            30,
            source="PP",
        ),
        # industry
        A(
            "industry.assembly_rough",
            "Industrial activities: rough assembly",
            300,
            0.60,
            25,
            80,
            100,
            100,
            50,
            source="PP",
        ),
        A(
            "industry.assembly_medium",
            "Industrial activities: medium assembly",
            500,
            0.60,
            22,
            80,
            150,
            150,
            100,
            source="PP",
        ),
        A(
            "industry.assembly_fine",
            "Industrial activities: fine assembly",
            750,
            0.70,
            19,
            80,
            150,
            150,
            100,
            source="PP",
        ),
        A(
            "industry.assembly_precision",
            "Industrial activities: precision assembly",
            1000,
            0.70,
            16,
            80,
            None,
        ),
    ]
}
del A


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
        raise UnknownActivity(
            f"activity {key!r} is not in the EN 12464-1 table (known: "
            f"{', '.join(sorted(ACTIVITIES))}){hint}"
        ) from None


#: EN 12464-1 Table 1: task Ē_m (lx) → immediate surroundings Ē_m (lx); at or below 200 lx
#: the surroundings need the task's own value
_SURROUNDING = ((750.0, 500.0), (500.0, 300.0), (300.0, 200.0))
SURROUNDING_U0 = 0.40
BACKGROUND_FRACTION = 1.0 / 3.0  # background Ē_m ≥ ⅓ of the immediate surroundings'
BACKGROUND_U0 = 0.10
SURFACE_U0 = 0.10  # walls and ceiling


def surrounding_requirement_lx(task_em_lx: float) -> float:
    """Ē_m required on the immediate surroundings of a task area needing `task_em_lx`."""
    for task, surround in _SURROUNDING:
        if task_em_lx >= task:
            return surround
    return float(task_em_lx)
