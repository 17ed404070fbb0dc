"""What this machine can hold: memory estimates for the sizes a user gives, checked before allocating.

Every size that makes vmc allocate in proportion to it (networks, lattice nodes, evaluation
targets, path points, joints, the rows of a learning curve) is checked here against the memory
this process may still take now (`available_memory`): the machine's (MemAvailable of
/proc/meminfo, else the free physical pages), and less where the process is held to less — its
address-space and data limits (`ulimit -v`, `ulimit -d`: RLIMIT_AS and RLIMIT_DATA, less what it
already maps) and its memory cgroup's limit (cgroup v2 memory.max, v1 memory.limit_in_bytes,
less what the cgroup uses but could not reclaim), the tightest of them. A refusal is one line
naming the value, the memory it would need and the limit, e.g.

    --lattice 64x64x64: 262 144 nodes need 512 GiB for the lattice distances; at most 9 742 nodes fit here
    --lattice 26x26x26: 17 576 nodes need 9.21 GiB ...; at most 5 621 nodes fit here (under this process's address-space limit, ulimit -v)

The estimates are the big arrays of the code (shapes in the comments), not every byte; a check
allows half of the available memory (`SHARE`), so what passes also leaves room for the rest.
"""

from __future__ import annotations

import os

FLOAT = 8  # bytes of a float64
SHARE = 0.5  # the part of the available memory one run may plan to use
# Fixed caps that do not depend on the machine (files vmc reads that are never big when genuine).
CONFIG_FILE_BYTES = 1 << 20  # a TOML configuration is kilobytes; 1 MiB is generous
NESTING = 32  # nested tables/arrays in a TOML file or a map header (a real one has < 10)
MAP_HEADER_CHARS = 4 << 20  # the JSON header of a map (a real one is ~10 kB per network)
# Floats the rule divides by, or multiplies into positions, kept where float64 stays exact enough:
# a schedule value's square and inverse stay normal numbers (1e-320 or 1e-200 would not).
SCHEDULE_LOW, SCHEDULE_HIGH = 1e-150, 1e150
A_RANGE_MAX = 1e100  # |A_r| entries at start (the book's are 10; 1e12 is how tests force divergence)
THETA_MAX = 1e3  # initial joint angles (radians, or length units for a sliding joint)
EXTENSION_MAX = 1e3  # the last segment's lengthening (length units; the book's arm is 0.64 long)


class LimitError(ValueError):
    """A size that does not fit this machine; the message names the value, the need and the limit."""


CGROUP_ROOT = "/sys/fs/cgroup"  # where the cgroup file systems are mounted
_UNLIMITED = 1 << 62  # a cgroup v1 "no limit" is 2^63 rounded down to a page
MACHINE = "the machine's available memory"


def machine_memory() -> int:
    """Bytes of the machine's memory available to a new allocation now (MemAvailable; else free pages)."""
    try:
        with open("/proc/meminfo", "rb") as f:
            for line in f:
                if line.startswith(b"MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return 4 << 30  # unknown platform: assume a modest 4 GiB


def _status_bytes(field: str) -> int:
    """A size of this process from /proc/self/status (VmSize, VmData), 0 if unknown."""
    try:
        with open("/proc/self/status", "rb") as f:
            for line in f:
                if line.startswith(field.encode() + b":"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return 0


def process_limits() -> list[tuple[int, str]]:
    """(bytes left, what limits them) for this process's address-space and data limits, where set."""
    try:
        import resource
    except ImportError:  # not a Unix
        return []
    out = []
    for which, used, what in (("RLIMIT_AS", "VmSize", "this process's address-space limit, ulimit -v"),
                              ("RLIMIT_DATA", "VmData", "this process's data limit, ulimit -d")):
        if not hasattr(resource, which):
            continue
        soft, _ = resource.getrlimit(getattr(resource, which))
        if soft != resource.RLIM_INFINITY and soft >= 0:
            out.append((max(soft - _status_bytes(used), 0), what))
    return out


def _read_number(path: str) -> int | None:
    """A cgroup file's number; None for "max", a missing file or anything else."""
    try:
        with open(path) as f:
            text = f.read().strip()
        return int(text)
    except (OSError, ValueError):
        return None


def _inactive_file(folder: str, keys: tuple[str, ...]) -> int:
    """Page cache the cgroup could reclaim (memory.stat), 0 if unknown."""
    try:
        with open(os.path.join(folder, "memory.stat")) as f:
            stat = dict(line.split()[:2] for line in f if len(line.split()) >= 2)
    except (OSError, ValueError):
        return 0
    for key in keys:
        if key in stat and stat[key].isdigit():
            return int(stat[key])
    return 0


def cgroup_limits(root: str | None = None, proc: str = "/proc/self") -> list[tuple[int, str]]:
    """(bytes left, what limits them) for each memory limit of this process's cgroup and its
    parents (v2 memory.max, v1 memory.limit_in_bytes): the limit, less the usage, plus the page
    cache it could reclaim (as MemAvailable counts it)."""
    root = CGROUP_ROOT if root is None else root
    try:
        with open(os.path.join(proc, "cgroup")) as f:
            lines = f.read().splitlines()
    except OSError:
        return []
    out = []
    for line in lines:
        parts = line.split(":", 2)
        if len(parts) != 3:
            continue
        hierarchy, controllers, path = parts
        if hierarchy == "0" and controllers == "":  # v2: at the root, or beside v1 as "unified"
            base = root if os.path.exists(os.path.join(root, "cgroup.controllers")) else os.path.join(root, "unified")
            files = ("memory.max", "memory.current", ("inactive_file",), "memory.max")
        elif "memory" in controllers.split(","):
            base = os.path.join(root, "memory")
            files = ("memory.limit_in_bytes", "memory.usage_in_bytes", ("total_inactive_file", "inactive_file"),
                     "memory.limit_in_bytes")
        else:
            continue
        limit_file, usage_file, inactive, name = files
        steps = [p for p in path.strip("/").split("/") if p]
        for i in range(len(steps), -1, -1):  # the cgroup, then each parent up to the mount's root
            folder = os.path.join(base, *steps[:i])
            limit = _read_number(os.path.join(folder, limit_file))
            if limit is None or limit >= _UNLIMITED:
                continue
            usage = _read_number(os.path.join(folder, usage_file)) or 0
            out.append((max(limit - usage + _inactive_file(folder, inactive), 0), f"this cgroup's memory limit, {name}"))
    return out


def memory_limits() -> list[tuple[int, str]]:
    """Every limit on what this process may still allocate: (bytes left, what it is), the machine first."""
    return [(machine_memory(), MACHINE)] + process_limits() + cgroup_limits()


def available_memory() -> int:
    """Bytes a new allocation of this process may take now: the tightest of `memory_limits`."""
    return min(n for n, _ in memory_limits())


def budget() -> int:
    """Bytes one run may plan for (a share of `available_memory`)."""
    return int(available_memory() * SHARE)


def here() -> str:
    """'here', and what holds this process to less than the machine's memory when something does
    (the end of a refusal: "at most 5 621 nodes fit here (under ... ulimit -v)")."""
    available = available_memory()
    for n, what in memory_limits():
        if n == available:
            return "here" if what == MACHINE else f"here (under {what})"
    return "here"


def size_text(n: float) -> str:
    """Bytes as text: '512 B', '1.5 KiB', '36 TiB', '8.2e+06 YiB'."""
    n = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB", "ZiB"):
        if n < 1024:
            return f"{n:.0f} {unit}" if unit == "B" or n >= 100 else f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} YiB"


def count_text(n: int) -> str:
    """A whole number with thin groups, '262 144'; huge ones as '1.2e+21'."""
    return f"{n:,}".replace(",", " ") if n < 10**15 else f"{float(n):.3g}"


def _largest(per_unit: float, fixed: float = 0.0, power: int = 1) -> int:
    """The largest n with fixed + per_unit * n**power <= budget."""
    room = max(budget() - fixed, 0)
    return max(int((room / per_unit) ** (1 / power)), 0)


# --- the estimates ---------------------------------------------------------------------------------


def network_bytes(nodes: int, joints: int) -> int:
    """One network's state: w (N, 4), θ (N, L), A (N, L, 4), B (N, 4, L) and working copies."""
    return FLOAT * nodes * (4 + joints + 8 * joints) * 3 + 4096  # x3: the step's temporaries; + generators


def lattice_bytes(nodes: int) -> int:
    """The lattice distances |r - s|² (N, N), built from the coordinate differences (N, N, 3)."""
    return FLOAT * 4 * nodes * nodes


def check_lattice(nodes: int, what: str) -> None:
    """`nodes` lattice (or gas) nodes: their N x N distance table must fit."""
    need = lattice_bytes(nodes)
    if need > budget():
        raise LimitError(f"{what}: {count_text(nodes)} nodes need {size_text(need)} for the lattice distances"
                         f"; at most {count_text(_largest(4 * FLOAT, power=2))} nodes fit {here()}")


def check_networks(seeds: int, nodes: int, joints: int, what: str) -> None:
    """`seeds` networks of `nodes` nodes for a `joints`-joint arm, learning in lockstep."""
    per = network_bytes(nodes, joints)
    need = seeds * per + lattice_bytes(nodes)
    if need > budget():
        raise LimitError(f"{what}: {count_text(seeds)} networks of {count_text(nodes)} nodes need "
                         f"{size_text(need)} for their state; at most "
                         f"{count_text(_largest(per, lattice_bytes(nodes)))} fit {here()}")


def check_targets(targets: int, seeds: int, nodes: int, joints: int, what: str) -> None:
    """An evaluation of `targets` targets per network: images (K, M, 4), the distances of every
    image to every node (K, M, N) and the moves' joint angles and positions (K, M, L + 7)."""
    per = FLOAT * seeds * (2 * nodes + 4 + 3 * (joints + 7))
    need = targets * per
    if need > budget():
        raise LimitError(f"{what}: {count_text(targets)} evaluation targets for {count_text(seeds)} networks of "
                         f"{count_text(nodes)} nodes need {size_text(need)}; at most {count_text(_largest(per))} "
                         f"fit {here()}")


def check_points(points: int, seeds: int, nodes: int, joints: int, what: str) -> None:
    """A path of `points` points, traced by each network in turn: targets, their distances to every
    node (M, N), joint angles and positions, and the arm's frames for the picture (M, L + 2, 4, 4)."""
    per = FLOAT * (3 + 2 * nodes + seeds * (joints + 3) + 16 * (joints + 2))
    need = points * per
    if need > budget():
        raise LimitError(f"{what}: {count_text(points)} path points need {size_text(need)}; at most "
                         f"{count_text(_largest(per))} fit {here()}")


def check_evaluations(steps: int, every: int, seeds: int, what: str) -> None:
    """A learning curve of `steps` steps measured every `every`: (steps / every + 2) rows of K errors
    each, kept for the CSV and the figure (the steps themselves are streamed, never stored)."""
    rows = steps // max(every, 1) + 3
    per = FLOAT * (seeds + 2) + 64  # the row's numbers and its Python bookkeeping
    need = rows * per
    if need > budget():
        raise LimitError(f"{what}: {count_text(rows)} evaluations of {count_text(seeds)} networks need "
                         f"{size_text(need)} for the curve; at most {count_text(_largest(per) * max(every, 1))} "
                         f"steps fit {here()} at this --eval-every")


def check_joints(joints: int, samples: int, what: str) -> None:
    """Sampling `samples` poses of a `joints`-joint arm: every joint's frame (S, L + 1, 4, 4)."""
    per = FLOAT * 16 * (joints + 1) * 3
    need = samples * per
    if need > budget():
        raise LimitError(f"{what}: {count_text(joints)} joints need {size_text(need)} to sample {count_text(samples)} "
                         f"poses; at most {count_text(max(_largest(per * samples / (joints + 1)) - 1, 0))} "
                         f"joints fit {here()}")


def check_nesting(data, what: str, most: int = NESTING) -> None:
    """Refuse lists and dicts nested deeper than `most` (walked without recursion)."""
    stack = [(data, 0)]
    while stack:
        value, depth = stack.pop()
        if depth > most:
            raise LimitError(f"{what} (nested deeper than {most})")
        if isinstance(value, dict):
            stack.extend((v, depth + 1) for v in value.values())
        elif isinstance(value, list):
            stack.extend((v, depth + 1) for v in value)
