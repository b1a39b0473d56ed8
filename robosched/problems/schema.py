"""A JSON Schema (draft 2020-12) per problem kind, describing the instance file as the
kinds' ``from_dict`` loaders read it, so editors and other tools can check a file before
robosched does.

The schema holds what one field says on its own: required fields, types, unknown fields
refused, and the integer bounds of :mod:`robosched.problems.common` (times at most
``MAX_TIME``, counts and capacities at most ``MAX_COUNT``). What needs several fields at
once stays with the loader: ids that refer to each other (a task's robots, a job's
machines), ids unique across objects, precedence cycles, a deadline before a task's
shortest finish, a travel matrix's size, the horizon, a coalition task no team can do.
JSON Schema also counts ``5.0`` as an integer, which the loader refuses. The other way
round, the schema refuses a few loose spellings the loader reads kindly: an empty string,
list or object as a wait of 0 or as no travel matrix, ``true`` as format version 1, and
booleans as coordinates.
"""

from __future__ import annotations

from typing import Any

from robosched.problems.common import MAX_COUNT, MAX_TIME

DIALECT = "https://json-schema.org/draft/2020-12/schema"
FORMAT_VERSION = 1  # the instance format this schema describes (robosched.io reads this one)

Schema = dict[str, Any]


# ---------------------------------------------------------------------------- building blocks
def _id(description: str) -> Schema:
    """A non-empty string id (``check_id``)."""
    return {"type": "string", "minLength": 1, "description": description}


def _ref(description: str) -> Schema:
    """A string naming an id defined elsewhere in the file (``check_known``)."""
    return {"type": "string", "description": description}


def _int(description: str, *, minimum: int = 0, maximum: int = MAX_TIME) -> Schema:
    """An integer in ``[minimum, maximum]`` (``check_int``)."""
    return {"type": "integer", "minimum": minimum, "maximum": maximum, "description": description}


def _nullable(schema: Schema) -> Schema:
    """``schema`` or ``null`` (the loader reads an explicit ``null`` as the field left out)."""
    inner = {k: v for k, v in schema.items() if k != "description"}
    out: Schema = {"anyOf": [inner, {"type": "null"}]}
    if "description" in schema:
        out["description"] = schema["description"]
    return out


def _array(items: Schema, description: str, *, min_items: int = 0, max_items: int | None = MAX_COUNT) -> Schema:
    out: Schema = {"type": "array", "items": items, "description": description}
    if min_items:
        out["minItems"] = min_items
    if max_items is not None:
        out["maxItems"] = max_items
    return out


def _object(properties: dict[str, Schema], required: list[str], description: str) -> Schema:
    """An object that refuses unknown fields, as every loader does (``check_fields``)."""
    return {
        "type": "object",
        "description": description,
        "properties": properties,
        "required": required,
        "additionalProperties": False,
    }


def _top(kind: str, title: str, description: str, properties: dict[str, Schema], required: list[str]) -> Schema:
    head: dict[str, Schema] = {
        "kind": {"const": kind, "description": "The problem kind."},
        "format_version": {"const": FORMAT_VERSION, "description": "Instance format version (default 1)."},
        "name": {"description": "Instance name; any value is read as text (robosched writes a string)."},
    }
    body = _object({**head, **properties}, ["kind", *required], description)
    return {"$schema": DIALECT, "$id": f"urn:robosched:instance:{kind}:{FORMAT_VERSION}", "title": title, **body}


def _failures(description: str) -> Schema:
    failure = _object(
        {"robot": _ref("Id of the robot that fails."), "time": _int("When it fails.")},
        ["robot", "time"],
        "A robot failure.",
    )
    return _nullable(_array(failure, description, max_items=None))  # no kind counts its failures


# ---------------------------------------------------------------------------- the kinds
def temporal_schema() -> Schema:
    """The temporal kind's file (:meth:`robosched.problems.TemporalProblem.from_dict`)."""
    task = _object(
        {
            "id": _id("Task id, unique among the tasks."),
            "durations": {
                "description": "Duration per robot able to do the task (robot id -> time), or one time for every "
                "robot.",
                "anyOf": [
                    {
                        "type": "object",
                        "minProperties": 1,
                        "propertyNames": {"minLength": 1},
                        "additionalProperties": _int("Duration on this robot."),
                    },
                    _int("Duration on every robot."),
                ],
            },
            "deadline": _nullable(_int("Latest finish.")),
            "release": _nullable(_int("Earliest start.")),
            "location": _nullable(
                {
                    "type": "array",
                    "items": {"type": "number"},
                    "minItems": 2,
                    "maxItems": 3,
                    "description": "2-D or 3-D coordinates, the same dimension for every located task.",
                }
            ),
        },
        ["id", "durations"],
        "A task.",
    )
    wait = _object(
        {
            "first": _ref("Task that finishes first."),
            "second": _ref("Task that starts at least `wait` after `first` finishes."),
            "wait": _nullable(_int("Minimum gap (default 0).")),
        },
        ["first", "second"],
        "A wait constraint.",
    )
    event = {
        "type": "string",
        "pattern": "^(origin|[\\s\\S]+:(start|finish))$",
        "description": "'origin' (time 0), 'TASK:start' or 'TASK:finish'.",
    }
    edge = _object(
        {
            "source": event,
            "target": event,
            "bound": _int("Upper bound of target - source.", minimum=-MAX_TIME),
        },
        ["source", "target", "bound"],
        "A general STN constraint X_target - X_source <= bound.",
    )
    proximity = _object(
        {
            "threshold": {"type": "number", "minimum": 0, "description": "Distance within which tasks may not "
                          "overlap (default 1)."},
            "metric": {"enum": ["manhattan", "euclidean", "chebyshev"], "description": "Distance (default "
                       "manhattan)."},
        },
        [],
        "Located tasks closer than the threshold may not overlap in time; null: no proximity rule.",
    )
    return _top(
        "temporal",
        "robosched temporal instance",
        "Temporal multi-robot scheduling (ScheduleNet STN): robots, tasks with a duration per robot, waits, "
        "STN edges, locations with a proximity rule, robot failures.",
        {
            "robots": _array(_id("Robot id, unique."), "The robots.", min_items=1),
            "tasks": _array(task, "The tasks.", min_items=1),
            "waits": _nullable(_array(wait, "Wait constraints.")),
            "stn_edges": _nullable(_array(edge, "General STN edges.")),
            "proximity": _nullable(proximity),
            "failures": _failures("Robot failures: the robot stops at `time` for good (once per robot)."),
        },
        ["robots", "tasks"],
    )


def coalition_schema() -> Schema:
    """The coalition kind's file (:meth:`robosched.problems.CoalitionProblem.from_dict`)."""
    names = {"type": "array", "items": {"type": "string"}, "description": "Capability names."}
    robot = _object(
        {
            "id": _id("Robot id, unique."),
            "capabilities": names,
            "payload": _int("Payload the robot carries.", maximum=MAX_COUNT),
        },
        ["id", "capabilities", "payload"],
        "A robot.",
    )
    task = _object(
        {
            "id": _id("Task id, unique."),
            "duration": _int("Duration."),
            "capabilities": {**names, "description": "Capabilities the team must cover (default none)."},
            "payload": _int("Payload the team must carry (default 0).", maximum=MAX_COUNT),
            "release": _nullable(_int("Earliest start (default 0).")),
        },
        ["id", "duration"],
        "A task.",
    )
    pair = {
        "type": "array",
        "prefixItems": [_ref("Task before."), _ref("Task after.")],
        "minItems": 2,
        "maxItems": 2,
        "description": "[before, after]: `after` starts once `before` has finished.",
    }
    return _top(
        "coalition",
        "robosched coalition instance",
        "Heterogeneous coalition scheduling (DBGM): robots with capabilities and payload, tasks done by subteams, "
        "precedence, robot failures.",
        {
            "capabilities": _array(_id("Capability name, unique."), "Every capability name used."),
            "robots": _array(robot, "The robots.", min_items=1),
            "tasks": _array(task, "The tasks.", min_items=1),
            "precedence": _nullable(_array(pair, "Precedence pairs (a DAG).")),
            "max_team_size": _int("Largest subteam (default 2).", minimum=1, maximum=MAX_COUNT),
            "failures": _failures("Robot failures: unavailable from `time` on (once per robot)."),
            "objective": {"enum": ["makespan", "resource_cost", "weighted"], "description": "Objective (default "
                          "weighted)."},
            "resource_weight": {
                "type": "number",
                "minimum": 0,
                "maximum": MAX_COUNT,
                "description": "Weight of the resource cost in the weighted objective (default 0.1; at most 6 "
                "decimal places).",
            },
        },
        ["capabilities", "robots", "tasks"],
    )


def transport_schema() -> Schema:
    """The transport kind's file (:meth:`robosched.problems.TransportProblem.from_dict`)."""
    station = _object(
        {
            "id": _id("Station id, unique."),
            "kind": {"enum": ["machine", "buffer", "tray"], "description": "Station kind (default machine)."},
            "capacity": _nullable(_int("Capacity of a buffer or tray (null: unlimited; a buffer needs one).",
                                       minimum=1, maximum=MAX_COUNT)),
            "setup": _int("Set-up time on a machine after a job arrives (default 0)."),
        },
        ["id"],
        "A station.",
    )
    station["allOf"] = [  # a buffer needs a capacity
        {
            "if": {"properties": {"kind": {"const": "buffer"}}, "required": ["kind"]},
            "then": {"required": ["capacity"], "properties": {"capacity": {"type": "integer"}}},
        }
    ]
    operation = _object(
        {
            "machines": {
                "description": "Eligible machine ids (one id may be given as a string).",
                "anyOf": [
                    {"type": "string"},
                    {"type": "array", "items": {"type": "string"}, "minItems": 1, "uniqueItems": True},
                ],
            },
            "processing": _int("Processing time."),
        },
        ["machines", "processing"],
        "An operation.",
    )
    job = _object(
        {
            "id": _id("Job id, unique."),
            "operations": _array(operation, "Operations, in order.", min_items=1),
            "start": _nullable(_ref("Tray or buffer where the job waits at time 0 (needed with robots).")),
            "end": _nullable(_ref("Tray or buffer it must reach when return_to_end.")),
        },
        ["id", "operations"],
        "A job.",
    )
    robot = _object(
        {"id": _id("Robot id, unique."), "start": _ref("Station where the robot starts.")},
        ["id", "start"],
        "A transport robot.",
    )
    ragged = {"type": "array", "items": {"type": "array"}}
    times = {"type": "array", "items": {"type": "array", "items": _int("Travel time.")}}
    zone = _object(
        {"id": _id("Zone id, unique."), "stations": {"type": "array", "items": {"type": "string"},
                                                      "description": "Station ids in the zone."}},
        ["id", "stations"],
        "An exclusion zone: at most one robot inside at a time.",
    )
    move = {"type": "array", "items": {"type": "string"}, "minItems": 2, "maxItems": 2,
            "description": "[from, to] station ids."}
    conflict = {"type": "array", "prefixItems": [move, move], "minItems": 2, "maxItems": 2,
                "description": "Two moves that may not run at the same time."}
    breakdown = _object(
        {"machine": _ref("Machine id."), "start": _int("Down from."), "end": _int("Repaired at (after start).")},
        ["machine", "start", "end"],
        "A machine breakdown over [start, end).",
    )
    out = _top(
        "transport",
        "robosched transport instance",
        "Job shop with transport robots (IFAC cell, Bilge-Ulusoy AGVs): stations, jobs, robots, travel "
        "matrices, zones, move conflicts, robot failures, machine breakdowns. No robots: a classic job shop.",
        {
            "stations": _array(station, "The stations.", min_items=1),
            "jobs": _array(job, "The jobs.", min_items=1),
            "robots": _nullable(_array(robot, "Transport robots (none: a classic job shop).")),
            "loaded": _nullable({**ragged, "description": "Loaded travel times, stations x stations in station "
                                 "order (integers; needed with robots; a robot takes the quickest route)."}),
            "empty": _nullable({**ragged, "description": "Empty travel times, stations x stations in station "
                                "order (integers; needed with robots; a robot takes the quickest route)."}),
            "blocking": {"type": "boolean", "description": "A job stays on its machine until picked up (default "
                         "false)."},
            "return_to_end": {"type": "boolean", "description": "Jobs must be carried to their end station (default "
                              "false)."},
            "zones": _nullable(_array(zone, "Exclusion zones.")),
            "move_conflicts": _nullable(_array(conflict, "Conflicting move pairs.")),
            "failures": _failures("Robot failures: no pick-up at or after `time` (once per robot)."),
            "breakdowns": _nullable(_array(breakdown, "Machine breakdowns.")),
        },
        ["stations", "jobs"],
    )
    # the matrices' entries are times once there are robots to travel (without, the loader ignores them)
    out["allOf"] = [
        {
            "if": {"properties": {"robots": {"type": "array", "minItems": 1}}, "required": ["robots"]},
            "then": {"required": ["loaded", "empty"], "properties": {"loaded": times, "empty": times}},
        }
    ]
    return out


SCHEMAS = {"temporal": temporal_schema, "coalition": coalition_schema, "transport": transport_schema}


def schema(kind: str) -> Schema:
    """The JSON Schema of ``kind``'s instance file (a fresh dict each call)."""
    from robosched.errors import InputError

    if kind not in SCHEMAS:
        raise InputError("KIND", f"unknown kind {kind!r} (one of {', '.join(SCHEMAS)})")
    return SCHEMAS[kind]()
