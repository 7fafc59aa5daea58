"""Ground users: layouts, the priority tier and mobility.

A scenario is made from its own seed (``scenario.seed``), separate from the
learning seed, so every algorithm in a comparison sees the same users.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, replace
from pathlib import Path

import torch

from rl_uav.errors import ConfigError, check_choice, check_finite_fields, check_range

LAYOUTS = ("hotspots", "uniform", "csv")
MOBILITY = ("static", "random_waypoint", "hotspot_cycle", "migration", "trace")


@dataclass
class ScenarioConfig:
    """Area, fleet and users. Defaults are the paper's Table 1 (the ``paper`` preset)."""

    name: str = "paper"
    area_m: float = 1000.0
    num_uavs: int = 3
    altitude_m: float = 100.0
    num_users: int | None = 100  # layout=csv: None = the CSV's row count (a value must match it)
    priority_ratio: float | None = 0.3  # layout=csv: None = the CSV's priority column (a value must match it)
    layout: str = "hotspots"
    num_hotspots: int = 3
    hotspot_fraction: float = 0.7
    hotspot_sigma_m: float = 80.0
    users_csv: str | None = None  # rows x,y,priority (metres, 0/1); layout=csv; mobility=trace: x,y,priority,slot
    mobility: str = "static"
    user_speed_mps: float = 1.5  # random_waypoint and migration: walking speed
    cycle_radius_m: float = 150.0  # hotspot_cycle: radius of each centre's loop
    venue_distance_m: float = 500.0  # migration: how far each crowd walks from its first venue to its second
    v_max_mps: float = 30.0
    slot_s: float = 5.0
    horizon: int = 50
    seed: int = 0
    # episode: every training episode draws a fresh layout (and tiers) from this config's
    # distribution (``draw_layouts``); the users of ``seed`` are then the evaluation's
    resample: str = "none"

    def validate(self, prefix: str = "scenario") -> ScenarioConfig:
        check_finite_fields(self, prefix)
        check_range(f"{prefix}.area_m", self.area_m, 0, None, lo_open=True)
        check_range(f"{prefix}.num_uavs", self.num_uavs, 1, 1000)
        check_range(f"{prefix}.altitude_m", self.altitude_m, 0, 10_000, lo_open=True)
        check_choice(f"{prefix}.layout", self.layout, LAYOUTS)
        csv = self.layout == "csv"
        if self.num_users is not None or not csv:
            check_range(f"{prefix}.num_users", self.num_users, 1, 1_000_000)
        if self.priority_ratio is not None or not csv:
            check_range(f"{prefix}.priority_ratio", self.priority_ratio, 0, 1)
        check_range(f"{prefix}.num_hotspots", self.num_hotspots, 1, 1000)
        check_range(f"{prefix}.hotspot_fraction", self.hotspot_fraction, 0, 1)
        check_range(f"{prefix}.hotspot_sigma_m", self.hotspot_sigma_m, 0, None, lo_open=True)
        if self.layout == "csv" and not self.users_csv:
            raise ConfigError(f"{prefix}.users_csv", "must name a CSV file of x,y,priority rows when layout=csv")
        check_choice(f"{prefix}.mobility", self.mobility, MOBILITY)
        if csv and self.mobility in ("hotspot_cycle", "migration"):
            raise ConfigError(f"{prefix}.mobility", f"{self.mobility} moves generated hotspots, and layout=csv has none: use static, random_waypoint or trace")
        if self.mobility == "trace" and not csv:
            raise ConfigError(f"{prefix}.mobility", "trace reads the users' positions per slot from scenario.users_csv: set scenario.layout=csv (or use scenario=trace)")
        check_range(f"{prefix}.user_speed_mps", self.user_speed_mps, 0, 100)
        check_range(f"{prefix}.cycle_radius_m", self.cycle_radius_m, 0, self.area_m / 2)
        check_range(f"{prefix}.venue_distance_m", self.venue_distance_m, 0, self.area_m * math.sqrt(2))
        check_range(f"{prefix}.v_max_mps", self.v_max_mps, 0, 1000, lo_open=True)
        check_range(f"{prefix}.slot_s", self.slot_s, 0, 3600, lo_open=True)
        check_range(f"{prefix}.horizon", self.horizon, 1, 100_000)
        check_range(f"{prefix}.seed", self.seed, 0, 2**63 - 1)
        check_choice(f"{prefix}.resample", self.resample, ["none", "episode"])
        if self.resample == "episode" and (csv or self.mobility != "static"):
            raise ConfigError(f"{prefix}.resample", "is episode, which draws generated layouts of static users: "
                              "use scenario.layout=hotspots or uniform with scenario.mobility=static")
        if self.mobility == "migration":
            walk = 2 * self.venue_distance_m / max(self.user_speed_mps, 1e-12)
            cycle = self.horizon * self.slot_s
            if walk > cycle:
                raise ConfigError(
                    f"{prefix}.user_speed_mps",
                    f"must be >= {2 * self.venue_distance_m / cycle:.3g} m/s: a crowd walks 2 x scenario.venue_distance_m = "
                    f"{2 * self.venue_distance_m:g} m per cycle of scenario.horizon x scenario.slot_s = {cycle:g} s",
                    self.user_speed_mps,
                )
        return self

    @property
    def hop_m(self) -> float:
        """Largest distance a UAV covers in one slot: v_max * dt."""
        return self.v_max_mps * self.slot_s


@dataclass
class Scenario:
    """Users of one scenario.

    ``users`` is ``[S, K, 2]``: S = 1 for static users, S = horizon when they move
    (snapshot t is slot t of one mobility cycle). ``priority`` is ``[K]`` bool.
    """

    cfg: ScenarioConfig
    users: torch.Tensor
    priority: torch.Tensor

    @property
    def num_users(self) -> int:
        return self.users.shape[-2]

    @property
    def num_snapshots(self) -> int:
        return self.users.shape[0]

    def snapshot_index(self, slot: torch.Tensor | int):
        """Snapshot of slot t (slot index modulo the cycle; 0 for static users)."""
        return slot % self.num_snapshots


def _csv_rows(path: str | Path, field: str, columns: tuple[str, ...]):
    """(header, rows as (line number, {column: stripped text})) of a CSV whose header holds ``columns``."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(field, "must be an existing file", str(path))
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(field, f"must be a readable UTF-8 text file ({type(e).__name__})", str(path)) from None
    reader = csv.DictReader(text.splitlines())
    header = [h.strip() for h in (reader.fieldnames or [])]
    missing = [c for c in columns if c not in header]
    if missing:
        raise ConfigError(field, f"must start with a header line {','.join(columns)}; missing {','.join(missing)} in {path}")
    rows = []
    for i, row in enumerate(reader, start=2):
        if None in row or any(v is None for v in row.values()):
            raise ConfigError(field, f"line {i} of {path} must hold exactly the header's {len(header)} fields")
        rows.append((i, {k.strip(): v.strip() for k, v in row.items()}))
    if not rows:
        raise ConfigError(field, "must hold at least one user row after the header", str(path))
    return header, rows


def _user_row(path, field: str, i: int, row: dict, area_m: float) -> tuple[float, float, bool]:
    """x, y, priority of one row: finite numbers inside the area, priority exactly 0 or 1."""
    try:
        x, y, p = float(row["x"]), float(row["y"]), float(row["priority"])
    except ValueError:
        raise ConfigError(field, f"line {i} of {path} must hold numbers x,y and priority 0/1", row) from None
    if not (math.isfinite(x) and math.isfinite(y) and 0 <= x <= area_m and 0 <= y <= area_m):
        raise ConfigError(field, f"line {i} of {path}: x and y must be finite and in [0, {area_m:g}] m (scenario.area_m)", (x, y))
    if p not in (0.0, 1.0):
        raise ConfigError(field, f"line {i} of {path}: priority must be 0 or 1", row["priority"])
    return x, y, p == 1.0


def read_users_csv(path: str | Path, area_m: float, field: str = "scenario.users_csv"):
    """Read ``x,y,priority`` rows (header required); returns positions [K, 2], priority [K].

    x and y must be finite numbers inside the area, priority exactly 0 or 1; every
    refusal is one line naming the file's line.
    """
    header, rows = _csv_rows(path, field, ("x", "y", "priority"))
    if "slot" in header:
        raise ConfigError(field, f"{path} has a slot column: it is a trace; read it with scenario.mobility=trace")
    users = [_user_row(path, field, i, row, area_m) for i, row in rows]
    xs, ys, prio = zip(*users)
    return torch.tensor([xs, ys], dtype=torch.float32).T.contiguous(), torch.tensor(prio)


def read_trace_csv(path: str | Path, area_m: float, slots: int, field: str = "scenario.users_csv"):
    """Read a user trace: ``x,y,priority,slot`` rows, one per user and slot (header required).

    Slots are whole numbers 0..slots-1 and every one must appear. A user is the k-th row
    of each slot (in file order), or, with an optional ``user`` column, the rows that
    share its id. Every user must be in every slot exactly once, with one priority
    throughout. Returns positions ``[slots, K, 2]`` and priority ``[K]``; every refusal
    is one line naming the file, the line and the field.
    """
    header, rows = _csv_rows(path, field, ("x", "y", "priority", "slot"))
    by_user = "user" in header
    per_slot: list[dict] = [{} for _ in range(slots)]  # slot -> {user key: (line, x, y, priority)}
    for i, row in rows:
        x, y, p = _user_row(path, field, i, row, area_m)
        try:
            slot = float(row["slot"])
        except ValueError:
            raise ConfigError(field, f"line {i} of {path}: slot must be a whole number in [0, {slots - 1}] (scenario.horizon = {slots})", row["slot"]) from None
        if not (math.isfinite(slot) and slot.is_integer() and 0 <= slot < slots):
            raise ConfigError(field, f"line {i} of {path}: slot must be a whole number in [0, {slots - 1}] (scenario.horizon = {slots})", row["slot"])
        users = per_slot[int(slot)]
        key = row["user"] if by_user else len(users)
        if key in users:
            raise ConfigError(field, f"line {i} of {path}: user {key!r} is in slot {int(slot)} twice (also line {users[key][0]})")
        users[key] = (i, x, y, p)
    empty = [t for t, users in enumerate(per_slot) if not users]
    if empty:
        raise ConfigError(field, f"{path} has no row with slot {empty[0]}: a trace needs every slot 0..{slots - 1} (scenario.horizon = {slots})")
    first = per_slot[0]
    for t, users in enumerate(per_slot[1:], start=1):
        for key, (line, *_rest, p) in users.items():
            if key not in first:
                raise ConfigError(field, f"line {line} of {path}: user {key!r} of slot {t} is not in slot 0 (every user must be in every slot)")
            if p != first[key][3]:
                raise ConfigError(field, f"line {line} of {path}: priority of user {key!r} is {int(p)} in slot {t} but {int(first[key][3])} in slot 0 (line {first[key][0]}); a user keeps its tier")
        gone = [key for key in first if key not in users]
        if gone:
            lines = [line for line, *_ in users.values()]
            where = f"lines {min(lines)}-{max(lines)}" if lines else "no lines"
            raise ConfigError(field, f"slot {t} of {path} ({where}) lacks user {gone[0]!r} of slot 0 (line {first[gone[0]][0]}): every user must be in every slot")
    keys = list(first)
    xy = torch.tensor([[users[k][1:3] for k in keys] for users in per_slot], dtype=torch.float32)  # [S, K, 2]
    priority = torch.tensor([first[k][3] for k in keys])
    return xy, priority


def _check_csv_matches(cfg: ScenarioConfig, priority: torch.Tensor) -> None:
    """With layout=csv the file fixes the users: a num_users or priority_ratio that disagrees is refused."""
    k, n_pri = priority.numel(), int(priority.sum())
    if cfg.num_users is not None and cfg.num_users != k:
        raise ConfigError("scenario.num_users", f"is {cfg.num_users} but {cfg.users_csv} holds {k} users: set scenario.num_users={k} or null")
    if cfg.priority_ratio is not None and round(cfg.priority_ratio * k) != n_pri:
        raise ConfigError(
            "scenario.priority_ratio",
            f"is {cfg.priority_ratio:g} but {cfg.users_csv} marks {n_pri} of {k} users as priority ({n_pri / k:.3g}): set it to null",
        )


def _hotspot_centres(cfg: ScenarioConfig, g: torch.Generator) -> torch.Tensor:
    margin = min(2 * cfg.hotspot_sigma_m + cfg.cycle_radius_m, cfg.area_m / 4)
    return margin + torch.rand(cfg.num_hotspots, 2, generator=g) * (cfg.area_m - 2 * margin)


def make_scenario(cfg: ScenarioConfig) -> Scenario:
    """Generate (or load) the users of ``cfg``, reproducibly from ``cfg.seed``."""
    cfg.validate()
    g = torch.Generator().manual_seed(int(cfg.seed))
    centres = _hotspot_centres(cfg, g)
    if cfg.mobility == "trace":  # the file holds every slot's positions
        trace, priority = read_trace_csv(cfg.users_csv, cfg.area_m, cfg.horizon)
        _check_csv_matches(cfg, priority)
        return Scenario(cfg, trace, priority)
    if cfg.layout == "csv":
        xy, priority = read_users_csv(cfg.users_csv, cfg.area_m)
        _check_csv_matches(cfg, priority)
        hotspot_of = torch.full((xy.shape[0],), -1, dtype=torch.long)  # CSV users belong to no hotspot
    else:
        k = cfg.num_users
        hotspot_of = torch.full((k,), -1, dtype=torch.long)  # which hotspot a user belongs to
        xy = torch.rand(k, 2, generator=g) * cfg.area_m
        if cfg.layout == "hotspots":
            n_hot = round(cfg.hotspot_fraction * k)
            hotspot_of[:n_hot] = torch.randint(cfg.num_hotspots, (n_hot,), generator=g)
            offsets = torch.randn(n_hot, 2, generator=g) * cfg.hotspot_sigma_m
            xy[:n_hot] = (centres[hotspot_of[:n_hot]] + offsets).clamp(0, cfg.area_m)
        priority = torch.zeros(k, dtype=torch.bool)
        priority[torch.randperm(k, generator=g)[: round(cfg.priority_ratio * k)]] = True

    users = _move(cfg, xy, hotspot_of, centres, g)
    return Scenario(cfg, users, priority)


def _move(cfg, xy, hotspot_of, centres, g) -> torch.Tensor:
    """User snapshots ``[S, K, 2]`` over one mobility cycle (S = horizon)."""
    if cfg.mobility == "static":
        return xy.unsqueeze(0)
    t_steps = cfg.horizon
    if cfg.mobility == "migration":
        return _migrate(cfg, xy, hotspot_of, centres, g)
    if cfg.mobility == "hotspot_cycle":
        # each hotspot centre runs a circle of radius R once per horizon; its users
        # keep their offset from it; users outside hotspots stay put
        phase0 = torch.rand(cfg.num_hotspots, generator=g) * 2 * math.pi
        angle = phase0 + 2 * math.pi * torch.arange(t_steps).unsqueeze(-1) / t_steps  # [T, H]
        ring = cfg.cycle_radius_m * torch.stack([torch.cos(angle) - torch.cos(phase0), torch.sin(angle) - torch.sin(phase0)], -1)
        shift = torch.zeros(t_steps, xy.shape[0], 2)
        in_hot = hotspot_of >= 0
        shift[:, in_hot] = ring[:, hotspot_of[in_hot]]
        return (xy.unsqueeze(0) + shift).clamp(0, cfg.area_m)
    # random_waypoint: walk at user_speed towards a random destination, pick a new
    # one on arrival (no pause). Vectorised over users; the loop is over slots.
    step = cfg.user_speed_mps * cfg.slot_s
    pos = xy.clone()
    dest = torch.rand(xy.shape, generator=g) * cfg.area_m
    out = torch.empty(t_steps, *xy.shape)
    for t in range(t_steps):
        out[t] = pos
        delta = dest - pos
        dist = delta.norm(dim=-1, keepdim=True)
        arrive = dist <= step
        pos = torch.where(arrive, dest, pos + delta / dist.clamp_min(1e-9) * step)
        fresh = torch.rand(xy.shape, generator=g) * cfg.area_m
        dest = torch.where(arrive, fresh, dest)
    return out


def _migrate(cfg, xy, hotspot_of, centres, g) -> torch.Tensor:
    """Crowds that walk between two venues and back once per cycle (``mobility=migration``).

    Each hotspot's crowd dwells at its first venue (the hotspot centre), walks at
    ``user_speed_mps`` to its second venue ``venue_distance_m`` away (a direction drawn
    from the scenario seed; the venue is kept inside the area), dwells there, and walks
    back: a match day, with a stadium and a transit hub. The dwell time is what the
    cycle (horizon x slot) leaves after the two walks, split evenly: a quarter of it
    before the first walk, half between the walks, a quarter after. Users keep their
    offsets in the crowd; users outside hotspots stay put.
    """
    angle = torch.rand(cfg.num_hotspots, generator=g) * 2 * math.pi
    margin = min(2 * cfg.hotspot_sigma_m, cfg.area_m / 4)
    venue = (centres + cfg.venue_distance_m * torch.stack([torch.cos(angle), torch.sin(angle)], -1)).clamp(margin, cfg.area_m - margin)
    cycle = cfg.horizon * cfg.slot_s
    walk = torch.linalg.vector_norm(venue - centres, dim=-1) / max(cfg.user_speed_mps, 1e-12)  # [H] seconds per walk
    dwell = (cycle - 2 * walk) / 4  # [H]: a quarter-dwell at the start and the end, a half-dwell between
    t = torch.arange(cfg.horizon, dtype=torch.float32).unsqueeze(-1) * cfg.slot_s  # [T, 1] seconds into the cycle
    out_leg = ((t - dwell) / walk.clamp_min(1e-9)).clamp(0, 1)
    back_leg = ((t - 3 * dwell - walk) / walk.clamp_min(1e-9)).clamp(0, 1)
    along = out_leg - back_leg  # [T, H]: 0 at the first venue, 1 at the second
    shift = torch.zeros(cfg.horizon, xy.shape[0], 2)
    in_hot = hotspot_of >= 0
    shift[:, in_hot] = (along.unsqueeze(-1) * (venue - centres))[:, hotspot_of[in_hot]]
    return (xy.unsqueeze(0) + shift).clamp(0, cfg.area_m)


def write_trace_csv(scenario: Scenario, path: str | Path) -> None:
    """Write the users of ``scenario`` as a trace (``user,x,y,priority,slot``, one row per user and
    slot, slots 0..horizon-1) that ``mobility=trace`` reads back to the same positions (to 0.01 m)."""
    from rl_uav.atomic import atomic_write

    snaps = scenario.snapshot_index(torch.arange(scenario.cfg.horizon))
    lines = ["user,x,y,priority,slot"]
    for t, s in enumerate(snaps.tolist()):  # one block of K rows per slot
        lines += [f"{k},{x:.2f},{y:.2f},{int(p)},{t}" for k, ((x, y), p) in enumerate(zip(scenario.users[s].tolist(), scenario.priority.tolist()))]
    atomic_write(path, lambda tmp: Path(tmp).write_text("\n".join(lines) + "\n"))


def draw_layouts(scenario: Scenario, seeds: torch.Tensor) -> torch.Tensor:
    """Fresh static layouts from ``scenario``'s distribution, one per seed: users ``[len(seeds), K, 2]``.

    Each is ``make_scenario`` of the same config with that seed, its users reordered so
    that its priority users sit where ``scenario``'s do: the tier vector (``scenario.priority``)
    holds for every layout, and the users are a set, so nothing else changes."""

    prio, normal = scenario.priority.nonzero().squeeze(-1), (~scenario.priority).nonzero().squeeze(-1)
    out = torch.empty(len(seeds), scenario.num_users, 2)
    for i, seed in enumerate(seeds.tolist()):  # one generator per layout: a loop over episodes' layouts, not users
        drawn = make_scenario(replace(scenario.cfg, seed=int(seed), resample="none"))
        out[i, prio] = drawn.users[0, drawn.priority]
        out[i, normal] = drawn.users[0, ~drawn.priority]
    return out
