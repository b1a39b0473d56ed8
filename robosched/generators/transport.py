"""Transport instances: the IFAC paper's robot cell, larger cells of its shape and of the
Bilge-Ulusoy shape, and a tiny one for exact tests.

The IFAC cell (dqn-jobshop-robot-transport, section 4): stations ``IN`` (start tray),
``M1..M5`` (machines, set-up 20 after each arrival), ``B1``, ``B2`` (buffers of capacity
1) and ``OUT`` (end tray); two robots ``U1`` (starts at ``IN``) and ``U2`` (starts at
``OUT``); 5 jobs of 4-5 operations, each on one machine in a random machine sequence
(distinct machines per job), processing ~ U{20..50}; jobs go from ``IN`` to ``OUT``
(``return_to_end``); blocking (a finished job holds its machine until it is picked up).

Transport: the paper gives a pick (empty approach) and a place (loaded move) of constant
12 time steps each, so ``empty`` and ``loaded`` are 12 between distinct stations and 0 to
the same station. Its "20 under collision avoidance" is the cost of one robot detouring
above the other; robosched does not model detours but forbids the situations that cause
them, as the paper's text states the constraints: only one robot at the trays at a time
(zone ``tray`` = {IN, OUT}), and the two outer stations next to the trays (M1, M5) may
not be reached from opposite sides at once (a move conflict M1->M5 against M5->M1).
So a schedule of ours never needs the 20-step detour; its moves are all 12.

``ifac-fixed``: the paper does not list its fixed instance's data, so we fix one draw of
``ifac-random`` (seed 2021, the year of the paper) and ship it; ``count`` must be 1.

``bilge-ulusoy-random`` (the DQN's transfer set): cells of the Bilge-Ulusoy (1995)
shape, for training a policy that must carry over to the 40 benchmark instances without
seeing them: a load/unload station ``L/U`` (tray; every job starts there), machines
``M1..M4`` (no set-up, unlimited machine buffers: non-blocking), two vehicles ``V1``,
``V2`` at ``L/U``, no return trip (the published makespans end with the last operation);
5-8 jobs of 2-4 operations (one in twenty has 5), consecutive operations on distinct
machines, processing ~ U{3..22} as in the benchmark's job sets. The travel matrix is,
with equal chance, the Manhattan distance between random points of a 7x7 grid
(symmetric; times 1..12), or a directed loop through the stations in a random order with
segments ~ 2 * U{1..3} plus a random symmetric detour of 0..2 (asymmetric, like the
benchmark's layouts 2-4); loaded and empty travel share the matrix, as in the benchmark.

``cell-20j`` and ``cell-50j``: the IFAC cell's shape, larger. ``cell-20j``: 20 jobs,
machines ``M1..M8`` (set-up 20 after each arrival), buffers ``B1..B4``, 3 robots;
``cell-50j``: 50 jobs, ``M1..M12``, ``B1..B6``, 6 robots. Each buffer's capacity is drawn
from U{1..2}; jobs of 4-6 operations on distinct machines in a random order, processing
~ U{20..50}; from ``IN`` to ``OUT`` (``return_to_end``), blocking, one tray zone {IN, OUT}.
Layout: the stations stand on a line, the trays side by side at its centre and half the
machines on each side; outward from the trays a side runs machine, buffer, machine,
machine, buffer, ... (a buffer after its first, third, ... machine, none at its outer end:
``cell-20j`` is M1 B1 M2 M3 B2 M4 IN OUT M5 B3 M6 M7 B4 M8). A move between stations
``d`` places apart takes 8 + d, loaded or empty (0 to the same station). Why not the
paper's constant 12: in a line of 14 or 20 stations a robot's position and the spread
of a job's machines should cost something (constant times make every robot equally near
every job, and a policy trained on such cells would never meet distance); 8 + d keeps a
job's mean move near the paper's 12 (about 13.6 in ``cell-20j``, 15 in ``cell-50j``; moves
take 9 to 21 and 9 to 27), so robots and machines stay about as loaded against each other
as in the IFAC cell, and keeps the triangle inequality (the entries are the quickest
routes). Move conflict in the IFAC manner: the two machines flanking the trays may not
be reached from opposite sides at once (``M4 -> M5`` against ``M5 -> M4`` in ``cell-20j``). Robots ``U1`` at ``IN``, ``U2`` at
``OUT``, the others spread over the line (``cell-20j``: ``U3`` at ``M1``; ``cell-50j``:
``U3..U6`` at ``M1``, ``M12``, ``M4``, ``M9``). Feasible by construction: blocking with
trays and buffers, so the rule dispatcher's deadlock avoidance schedules every draw, and
the serial plan (one job at a time) is always a schedule.

``agv-30j``: the Bilge-Ulusoy shape of ``bilge-ulusoy-random``, larger: ``L/U`` and
machines ``M1..M6`` (no set-up, non-blocking, no buffers), four vehicles ``V1..V4`` at
``L/U``, no return trip; 30 jobs of 2-4 operations (one in twenty has 5), consecutive
operations on distinct machines, processing ~ U{3..22}; the travel matrix from the same
two layout families over the 7 stations. Non-blocking: every draw has schedules.

``tiny``: 3 jobs of 2-3 operations on 2 machines (``M1``, ``M2``; set-up 1), one robot,
a start tray ``IN``, an end tray ``OUT`` and a buffer ``B1`` (capacity 1); processing
~ U{2..9}, symmetric travel ~ U{1..4} (0 on the diagonal), blocking, return to ``OUT``.
"""

from __future__ import annotations

import numpy as np

from robosched.problems.transport import Job, MoveConflict, Operation, Station, TransportProblem, TransportRobot, Zone

IFAC_MACHINES = tuple(f"M{i}" for i in range(1, 6))
IFAC_SETUP = 20
IFAC_TRANSPORT = 12
IFAC_FIXED_SEED = 2021


def presets() -> dict[str, str]:
    return {
        "ifac-random": "IFAC cell: 5 machines (set-up 20), 2 buffers, trays, 2 robots; 5 jobs of 4-5 ops, 20-50",
        "ifac-fixed": f"IFAC cell with one fixed job set (seed {IFAC_FIXED_SEED}); count must be 1",
        "bilge-ulusoy-random": "Bilge-Ulusoy shape: L/U + 4 machines, 2 AGVs, no buffers; 5-8 jobs of 2-4 ops, 3-22",
        "cell-20j": "IFAC shape, larger: 8 machines (set-up 20), 4 buffers, trays, 3 robots; 20 jobs of 4-6 ops, 20-50",
        "cell-50j": "IFAC shape, larger: 12 machines (set-up 20), 6 buffers, trays, 6 robots; 50 jobs of 4-6 ops, 20-50",
        "agv-30j": "Bilge-Ulusoy shape, larger: L/U + 6 machines, 4 AGVs, no buffers; 30 jobs of 2-4 ops, 3-22",
        "tiny": "3 jobs x 2-3 ops, 2 machines, 1 robot, blocking; for exact-vs-exact tests",
    }


def _constant_matrix(n: int, value: int) -> tuple[tuple[int, ...], ...]:
    return tuple(tuple(0 if a == b else value for b in range(n)) for a in range(n))


def ifac_instance(rng: np.random.Generator, name: str) -> TransportProblem:
    stations = (
        Station("IN", "tray"),
        *(Station(m, "machine", setup=IFAC_SETUP) for m in IFAC_MACHINES),
        Station("B1", "buffer", capacity=1),
        Station("B2", "buffer", capacity=1),
        Station("OUT", "tray"),
    )
    jobs = []
    for j in range(5):
        n_ops = int(rng.integers(4, 6))
        sequence = rng.permutation(len(IFAC_MACHINES))[:n_ops]
        ops = tuple(Operation((IFAC_MACHINES[int(m)],), int(rng.integers(20, 51))) for m in sequence)
        jobs.append(Job(f"J{j + 1}", ops, start="IN", end="OUT"))
    n = len(stations)
    return TransportProblem(
        stations=stations,
        jobs=tuple(jobs),
        robots=(TransportRobot("U1", "IN"), TransportRobot("U2", "OUT")),
        loaded=_constant_matrix(n, IFAC_TRANSPORT),
        empty=_constant_matrix(n, IFAC_TRANSPORT),
        blocking=True,
        return_to_end=True,
        zones=(Zone("tray", frozenset({"IN", "OUT"})),),
        move_conflicts=(MoveConflict(("M1", "M5"), ("M5", "M1")),),
        name=name,
    )


#: the large cells: (jobs, machines, robots' start stations beyond U1 at IN and U2 at OUT)
CELL_PRESETS: dict[str, tuple[int, int, tuple[str, ...]]] = {
    "cell-20j": (20, 8, ("M1",)),
    "cell-50j": (50, 12, ("M1", "M12", "M4", "M9")),
}
CELL_BASE = 8  # a move d stations apart takes CELL_BASE + d
AGV_PRESETS: dict[str, tuple[int, int, int]] = {"agv-30j": (30, 6, 4)}  # jobs, machines, vehicles


def cell_line(n_machines: int) -> list[str]:
    """The large cell's stations in line order: half the machines on each side of the
    trays; outward from them machine, buffer, machine, machine, buffer, ... (a buffer after
    the first, third, ... machine of a side, none at its outer end); buffers numbered from
    the left."""
    half = n_machines // 2

    def side(machines: list[str]) -> list[str]:  # from the trays outward
        out: list[str] = []
        for k, m in enumerate(machines):
            out += [m, "B"] if k % 2 == 0 and k < half - 1 else [m]
        return out

    left = side([f"M{m}" for m in range(half, 0, -1)])[::-1]
    right = side([f"M{m}" for m in range(half + 1, n_machines + 1)])
    line = [*left, "IN", "OUT", *right]
    count = iter(range(1, len(line) + 1))
    return [f"B{next(count)}" if x == "B" else x for x in line]


def cell_instance(rng: np.random.Generator, name: str, n_jobs: int, n_machines: int, extra_robots: tuple[str, ...]) -> TransportProblem:
    line = cell_line(n_machines)
    pos = {sid: i for i, sid in enumerate(line)}
    machines = tuple(f"M{i}" for i in range(1, n_machines + 1))
    buffers = sorted((x for x in line if x.startswith("B")), key=lambda b: int(b[1:]))
    stations = (
        Station("IN", "tray"),
        *(Station(m, "machine", setup=IFAC_SETUP) for m in machines),
        *(Station(b, "buffer", capacity=int(rng.integers(1, 3))) for b in buffers),
        Station("OUT", "tray"),
    )
    jobs = []
    for j in range(n_jobs):
        n_ops = int(rng.integers(4, 7))
        sequence = rng.permutation(n_machines)[:n_ops]
        ops = tuple(Operation((machines[int(m)],), int(rng.integers(20, 51))) for m in sequence)
        jobs.append(Job(f"J{j + 1}", ops, start="IN", end="OUT"))
    travel = tuple(
        tuple(0 if a.id == b.id else CELL_BASE + abs(pos[a.id] - pos[b.id]) for b in stations) for a in stations
    )
    inner = (f"M{n_machines // 2}", f"M{n_machines // 2 + 1}")  # the machines flanking the trays
    robots = (
        TransportRobot("U1", "IN"),
        TransportRobot("U2", "OUT"),
        *(TransportRobot(f"U{3 + i}", at) for i, at in enumerate(extra_robots)),
    )
    return TransportProblem(
        stations=stations,
        jobs=tuple(jobs),
        robots=robots,
        loaded=travel,
        empty=travel,
        blocking=True,
        return_to_end=True,
        zones=(Zone("tray", frozenset({"IN", "OUT"})),),
        move_conflicts=(MoveConflict(inner, inner[::-1]),),
        name=name,
    )


def _bu_layout(rng: np.random.Generator, n: int) -> tuple[tuple[int, ...], ...]:
    if rng.random() < 0.5:
        pts = rng.integers(0, 7, size=(n, 2))
        d = [[int(abs(pts[a] - pts[b]).sum()) for b in range(n)] for a in range(n)]
        for a in range(n):
            for b in range(n):
                if a != b and d[a][b] == 0:
                    d[a][b] = 1  # two stations on one grid point are still apart
    else:
        order = [int(x) for x in rng.permutation(n)]
        seg = [2 * int(rng.integers(1, 4)) for _ in range(n)]
        pos = {station: i for i, station in enumerate(order)}
        detour = rng.integers(0, 3, size=(n, n))
        d = [[0] * n for _ in range(n)]
        for a in range(n):
            for b in range(n):
                if a != b:
                    i, j = pos[a], pos[b]
                    loop = sum(seg[(i + k) % n] for k in range((j - i) % n))
                    d[a][b] = loop + int(min(detour[a][b], detour[b][a]))
    return tuple(tuple(r) for r in d)


def bilge_ulusoy_instance(
    rng: np.random.Generator, name: str, n_jobs: int | None = None, n_machines: int = 4, n_vehicles: int = 2
) -> TransportProblem:
    """A Bilge-Ulusoy-shaped cell; ``n_jobs=None`` draws 5-8 jobs (``bilge-ulusoy-random``)."""
    machines = tuple(f"M{i}" for i in range(1, n_machines + 1))
    stations = (Station("L/U", "tray"), *(Station(m, "machine") for m in machines))
    jobs = []
    for j in range(int(rng.integers(5, 9)) if n_jobs is None else n_jobs):
        n_ops = 5 if rng.random() < 0.05 else int(rng.integers(2, 5))
        seq: list[str] = []
        while len(seq) < n_ops:
            m = machines[int(rng.integers(0, n_machines))]
            if not seq or seq[-1] != m:
                seq.append(m)
        ops = tuple(Operation((m,), int(rng.integers(3, 23))) for m in seq)
        jobs.append(Job(f"J{j + 1}", ops, start="L/U", end="L/U"))
    travel = _bu_layout(rng, len(stations))
    return TransportProblem(
        stations=stations,
        jobs=tuple(jobs),
        robots=tuple(TransportRobot(f"V{i}", "L/U") for i in range(1, n_vehicles + 1)),
        loaded=travel,
        empty=travel,
        blocking=False,
        return_to_end=False,
        name=name,
    )


def tiny_instance(rng: np.random.Generator, name: str) -> TransportProblem:
    stations = (
        Station("IN", "tray"),
        Station("M1", "machine", setup=1),
        Station("M2", "machine", setup=1),
        Station("B1", "buffer", capacity=1),
        Station("OUT", "tray"),
    )
    n = len(stations)
    travel = [[0] * n for _ in range(n)]
    for a in range(n):
        for b in range(a + 1, n):
            travel[a][b] = travel[b][a] = int(rng.integers(1, 5))
    jobs = []
    for j in range(3):
        n_ops = int(rng.integers(2, 4))
        first = int(rng.integers(0, 2))
        machines = [("M1", "M2")[(first + k) % 2] for k in range(n_ops)]  # alternate: no self-loop
        ops = tuple(Operation((m,), int(rng.integers(2, 10))) for m in machines)
        jobs.append(Job(f"J{j + 1}", ops, start="IN", end="OUT"))
    matrix = tuple(tuple(r) for r in travel)
    return TransportProblem(
        stations=stations,
        jobs=tuple(jobs),
        robots=(TransportRobot("U1", "IN"),),
        loaded=matrix,
        empty=matrix,
        blocking=True,
        return_to_end=True,
        name=name,
    )


def generate_one(preset: str, rng: np.random.Generator, name: str) -> TransportProblem:
    if preset == "ifac-fixed":
        return ifac_instance(np.random.default_rng(IFAC_FIXED_SEED), "ifac-fixed")
    if preset == "ifac-random":
        return ifac_instance(rng, name)
    if preset == "bilge-ulusoy-random":
        return bilge_ulusoy_instance(rng, name)
    if preset in CELL_PRESETS:
        return cell_instance(rng, name, *CELL_PRESETS[preset])
    if preset in AGV_PRESETS:
        return bilge_ulusoy_instance(rng, name, *AGV_PRESETS[preset])
    return tiny_instance(rng, name)
