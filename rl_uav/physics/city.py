"""An explicit city: buildings that block links, and correlated shadowing (ITU-R P.1410).

Pure physics: torch only, no RL. The paper's LoS probability (Al-Hourani's sigmoid) is a
statistical fit to cities drawn from ITU-R P.1410's three parameters: alpha, the fraction
of the ground that is built on; beta, buildings per km^2; gamma, the scale of the
Rayleigh-distributed building heights. Here one such city is drawn per scenario seed,
as SPEC 4c fixes: a Manhattan grid of square buildings of width W = 1000 sqrt(alpha / beta) m
at spacing S = 1000 / sqrt(beta) m (so alpha = W^2 / S^2 and beta = 10^6 / S^2), at a random
offset, heights ~ Rayleigh(gamma). A user-UAV link is line of sight (LoS) when the straight
segment between them clears every building; otherwise it is NLoS.

Exact and batched. A segment can only meet the buildings whose footprints its ground
projection crosses: along its dominant axis (the one it runs further in) it passes at most
ceil(span / S) + 1 building columns, and inside one column (width W) it moves less than W
along the other axis, so it meets at most two rows there. Each link is therefore tested
against <= 2 (span / S + 2) boxes (a slab test each) instead of every building.

Two conventions (the statistical model is about outdoor terminals, and a drawn user may
stand on a footprint):
* the building on whose footprint the user stands does not block its links (the user is
  at its wall, outdoors), so a UAV straight above any user is LoS;
* grazing (touching a face, an edge or the roof's height exactly) is clear.

Shadowing: log-normal, sigma dB, with exponential spatial correlation in both ends of
the link, corr = exp(-(|dx_uav| + |dy_uav| + |dx_user| + |dy_user|) / d_c) (separable, so
exact on a lattice: the field is drawn on a 4-D lattice of cell ``shadowing_cell_m`` by one
Cholesky factor per axis and read at each link's lattice cell). A fixed function of the
two positions: every table built on the same city sees the same shadowing.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import torch

from rl_uav.errors import ConfigError, check_choice, check_finite_fields, check_range

#: ITU-R P.1410 (alpha: built-up fraction, beta: buildings / km^2, gamma: Rayleigh height scale [m]),
#: keyed as the channel's LoS presets (SPEC 4c)
ENVIRONMENTS: dict[str, tuple[float, float, float]] = {
    "suburban": (0.1, 750.0, 8.0),
    "urban": (0.3, 500.0, 15.0),
    "dense_urban": (0.5, 300.0, 20.0),
    "highrise": (0.5, 300.0, 50.0),
}

#: the shadowing lattice's cells are at most this many (4-D: UAV x, y, user x, y), 64 MiB of floats
MAX_SHADOW_CELLS = 2**24
#: sets of points whose LoS states a city keeps (the graph's, the condenser's pool, a few more)
LOS_CACHE_ENTRIES = 8
#: segment-box tests per chunk: small enough for the temporaries to stay in cache (measured here, under
#: load, on 100 k links: 2.0 s at 2^18 against 6.2 s at 2^22 and 2.5 s at 2^16)
CHUNK_TESTS = 2**18


@dataclass
class CityConfig:
    """``channel.city``: the city drawn when ``channel.los_model=city``."""

    environment: str | None = None  # an ENVIRONMENTS key; None: the same as channel.los
    seed_offset: int = 0  # the city of scenario seed s is drawn from seed s + seed_offset
    user_height_m: float = 1.5  # where the user's end of the segment is (the path loss keeps SPEC's ground users)
    shadowing_sigma_db: float = 0.0  # 0: no shadowing
    decorrelation_m: float = 50.0  # d_c of the exponential correlation
    shadowing_cell_m: float = 25.0  # the shadowing lattice's cell (<< d_c keeps the lattice faithful)
    # stage 1: whether the condensers build their graph on the true city (city) or on the
    # statistical sigmoid, as a practitioner without a city map would (textbook)
    condensers: str = "textbook"

    def validate(self, prefix: str = "channel.city", los_preset: str | None = None, used: bool = True) -> CityConfig:
        """``used``: the channel draws the city (``los_model=city``); every field is checked either way."""
        check_finite_fields(self, prefix)
        if self.environment is not None:
            check_choice(f"{prefix}.environment", self.environment, list(ENVIRONMENTS))
        elif used and los_preset not in ENVIRONMENTS:
            raise ConfigError(f"{prefix}.environment", f"must be set ({', '.join(ENVIRONMENTS)}) when channel.los is {los_preset}")
        check_range(f"{prefix}.seed_offset", self.seed_offset, 0, 2**62)
        check_range(f"{prefix}.user_height_m", self.user_height_m, 0, 100)
        check_range(f"{prefix}.shadowing_sigma_db", self.shadowing_sigma_db, 0, 30)
        check_range(f"{prefix}.decorrelation_m", self.decorrelation_m, 0, None, lo_open=True)
        check_range(f"{prefix}.shadowing_cell_m", self.shadowing_cell_m, 0, None, lo_open=True)
        check_choice(f"{prefix}.condensers", self.condensers, ["textbook", "city"])
        return self

    def environment_of(self, los_preset: str) -> str:
        return self.environment if self.environment is not None else los_preset


def grid_geometry(environment: str) -> tuple[float, float, float]:
    """(spacing S, width W, height scale gamma) in metres of an ITU-R environment's grid."""
    alpha, beta, gamma = ENVIRONMENTS[environment]
    return 1000.0 / math.sqrt(beta), 1000.0 * math.sqrt(alpha / beta), gamma


class City:
    """B cities of one environment on ``[0, side_m]^2`` (one for a scenario; many for statistics).

    ``origin`` ``[B, 2]``: the lower corner of building (0, 0), in [-S, 0); ``heights``
    ``[B, n, n]``: building (i, j) covers [ox + i S, ox + i S + W] x [oy + j S, oy + j S + W].
    ``shadow_db`` ``[g, g, g, g]`` (city 0 only) or None.
    """

    def __init__(self, environment: str, side_m: float, generator: torch.Generator, count: int = 1,
                 user_height_m: float = 1.5, shadowing_sigma_db: float = 0.0, decorrelation_m: float = 50.0,
                 shadowing_cell_m: float = 25.0):
        self.environment = environment
        self.spacing_m, self.width_m, gamma = grid_geometry(environment)
        self.side_m = float(side_m)
        self.user_height_m = float(user_height_m)
        n = math.ceil(side_m / self.spacing_m) + 1  # columns from the offset in [-S, 0) past side_m
        self.origin = -self.spacing_m * torch.rand(count, 2, generator=generator, dtype=torch.float64)
        u = torch.rand(count, n, n, generator=generator, dtype=torch.float64)
        self.heights = gamma * torch.sqrt(-2.0 * torch.log1p(-u))  # Rayleigh(gamma) by inversion
        self.shadow_db = None
        self.shadow_cell_m = float(shadowing_cell_m)
        if shadowing_sigma_db > 0:
            self.shadow_db = correlated_field(side_m, shadowing_cell_m, decorrelation_m, generator) * shadowing_sigma_db
        self._los_cache: dict[str, torch.Tensor] = {}

    @classmethod
    def from_layout(cls, spacing_m: float, width_m: float, origin: torch.Tensor, heights: torch.Tensor,
                    side_m: float, user_height_m: float = 1.5) -> City:
        """A city of given buildings (hand-built cases, tests): ``origin`` ``[B, 2]``, ``heights`` ``[B, n, n]``."""
        if not 0 < width_m < spacing_m:
            raise ConfigError("width_m", f"must be in (0, spacing_m={spacing_m:g})", width_m)
        city = object.__new__(cls)
        city.environment, city.spacing_m, city.width_m, city.side_m = "custom", float(spacing_m), float(width_m), float(side_m)
        city.user_height_m = float(user_height_m)
        city.origin, city.heights = origin.double().reshape(-1, 2), heights.double().reshape(origin.reshape(-1, 2).shape[0], *heights.shape[-2:])
        city.shadow_db, city.shadow_cell_m, city._los_cache = None, 25.0, {}
        return city

    @property
    def num_cities(self) -> int:
        return self.heights.shape[0]

    # -- geometry -----------------------------------------------------------------
    def on_footprint(self, xy: torch.Tensor, city: torch.Tensor | None = None) -> torch.Tensor:
        """Whether ground points ``[..., 2]`` stand on a building's footprint, ``[...]``."""
        city = torch.zeros(xy.shape[:-1], dtype=torch.long) if city is None else city
        rel = (xy.double() - self.origin[city]) / self.spacing_m
        inside = (rel - rel.floor()) * self.spacing_m <= self.width_m
        return inside.all(-1)

    def blocked(self, start: torch.Tensor, end: torch.Tensor, city: torch.Tensor | None = None) -> torch.Tensor:
        """Whether the segments ``start -> end`` (``[L, 3]`` x, y, z each, start = the user) meet a
        building other than the one the start stands on, ``[L]`` bool. ``city`` ``[L]``: each
        segment's city (default city 0)."""
        start, end = start.double(), end.double()
        city = torch.zeros(start.shape[0], dtype=torch.long) if city is None else city
        out = torch.zeros(start.shape[0], dtype=torch.bool)
        d = end - start
        along_x = d[:, 0].abs() >= d[:, 1].abs()
        moving = (d[:, 0] != 0) | (d[:, 1] != 0)  # a vertical segment meets only the user's own building
        for dominant_x in (True, False):
            sel = (along_x == dominant_x) & moving
            if not bool(sel.any()):
                continue
            idx = sel.nonzero().squeeze(-1)
            s, e, c = start[idx], end[idx], city[idx]
            if not dominant_x:  # the grid is the same along y: swap the axes (and the heights' indices)
                s, e = s[:, [1, 0, 2]], e[:, [1, 0, 2]]
            out[idx] = self._blocked_along_x(s, e, c, transposed=not dominant_x)
        return out

    def _blocked_along_x(self, s, e, city, transposed: bool) -> torch.Tensor:
        sp, w = self.spacing_m, self.width_m
        ox, oy = (self.origin[city, 1], self.origin[city, 0]) if transposed else (self.origin[city, 0], self.origin[city, 1])
        heights = self.heights.transpose(1, 2) if transposed else self.heights
        n = heights.shape[-1]
        x0, x1 = torch.minimum(s[:, 0], e[:, 0]), torch.maximum(s[:, 0], e[:, 0])
        first = torch.ceil((x0 - ox - w) / sp).clamp(0, n - 1).long()  # the first column whose right edge is >= x0
        last = torch.floor((x1 - ox) / sp).clamp(-1, n - 1).long()  # the last whose left edge is <= x1
        count = (last - first + 1).clamp_min(0)
        out = torch.zeros(s.shape[0], dtype=torch.bool)
        cols = int(count.max()) if count.numel() else 0
        if cols == 0:
            return out
        step = max(1, CHUNK_TESTS // (2 * cols))
        for a in range(0, s.shape[0], step):  # chunks of links, to bound memory
            b = min(s.shape[0], a + step)
            out[a:b] = self._chunk(s[a:b], e[a:b], city[a:b], ox[a:b], oy[a:b], heights, first[a:b], count[a:b], cols)
        return out

    def _chunk(self, s, e, city, ox, oy, heights, first, count, cols) -> torch.Tensor:
        sp, w = self.spacing_m, self.width_m
        n = heights.shape[-1]
        px, py, pz = (s[:, k : k + 1] for k in range(3))  # [L, 1]
        dx, dy, dz = ((e[:, k] - s[:, k]).unsqueeze(-1) for k in range(3))
        ox, oy = ox.unsqueeze(-1), oy.unsqueeze(-1)
        col = first.unsqueeze(-1) + torch.arange(cols)  # [L, C]
        valid_col = torch.arange(cols) < count.unsqueeze(-1)
        left = ox + col * sp
        # the segment's parameter t over the column's x-slab (|dx| > 0 along the dominant axis)
        ta, tb = (left - px) / dx, (left + w - px) / dx
        tx0, tx1 = torch.minimum(ta, tb), torch.maximum(ta, tb)
        # the y-range the segment covers inside the column (clipped to the segment itself)
        ya, yb = py + dy * tx0.clamp(0, 1), py + dy * tx1.clamp(0, 1)
        ylo = torch.minimum(ya, yb)
        row0 = torch.ceil((ylo - oy - w) / sp).long()  # the first row whose top edge is >= ylo
        rows = row0.unsqueeze(-1) + torch.arange(2)  # [L, C, 2]: the y-range (< W long) meets <= 2 rows
        valid = valid_col.unsqueeze(-1) & (rows >= 0) & (rows < n)
        bottom = oy.unsqueeze(-1) + rows * sp
        dyy = dy.unsqueeze(-1)
        pyy = py.unsqueeze(-1)
        flat = dyy == 0
        safe_dy = torch.where(flat, torch.ones_like(dyy), dyy)
        tc, td = (bottom - pyy) / safe_dy, (bottom + w - pyy) / safe_dy
        inside_y = (pyy >= bottom) & (pyy <= bottom + w)  # a segment with dy = 0: in the row's band or not at all
        ty0 = torch.where(flat, torch.where(inside_y, -math.inf, math.inf), torch.minimum(tc, td))
        ty1 = torch.where(flat, torch.where(inside_y, math.inf, -math.inf), torch.maximum(tc, td))
        t_enter = torch.maximum(tx0.unsqueeze(-1), ty0)  # where the infinite line enters the box's footprint
        t_in = t_enter.clamp_min(0.0)
        t_out = torch.minimum(torch.minimum(tx1.unsqueeze(-1), ty1), torch.ones_like(ty1))
        # the lower of the segment's heights over its stretch on the footprint (it is monotone in t)
        dzz, pzz = dz.unsqueeze(-1), pz.unsqueeze(-1)
        z_low = torch.minimum(pzz + dzz * t_in, pzz + dzz * t_out)
        h = heights[city.view(-1, 1, 1), col.clamp(0, n - 1).unsqueeze(-1), rows.clamp(0, n - 1)]
        # t_enter > 0: the user does not stand on this footprint (its own building never blocks)
        hit = valid & (t_enter > 0) & (t_in < t_out) & (z_low < h)
        return hit.flatten(1).any(-1)

    # -- links --------------------------------------------------------------------
    def los(self, uav_xy: torch.Tensor, users_xy: torch.Tensor, altitude_m: float) -> torch.Tensor:
        """LoS state ``[S, C, K]`` (bool) of UAVs at ``uav_xy`` ``[C, 2]`` (altitude ``altitude_m``)
        to users ``[S, K, 2]`` (or ``[K, 2]``), in city 0. Computed once per set of points and
        kept: the environment, the planners given the city and the evaluation share it."""
        if users_xy.dim() == 2:
            users_xy = users_xy.unsqueeze(0)
        key = _points_key(uav_xy, users_xy, altitude_m)
        if key not in self._los_cache:
            if len(self._los_cache) >= LOS_CACHE_ENTRIES:  # resampled layouts make new user sets every reset
                self._los_cache.pop(next(iter(self._los_cache)))
            sn, k = users_xy.shape[:2]
            c = uav_xy.shape[0]
            user = torch.cat([users_xy.double(), torch.full((sn, k, 1), self.user_height_m, dtype=torch.float64)], -1)
            uav = torch.cat([uav_xy.double(), torch.full((c, 1), float(altitude_m), dtype=torch.float64)], -1)
            start = user.unsqueeze(1).expand(sn, c, k, 3).reshape(-1, 3)
            end = uav.view(1, c, 1, 3).expand(sn, c, k, 3).reshape(-1, 3)
            self._los_cache[key] = ~self.blocked(start, end).view(sn, c, k)
        return self._los_cache[key]

    def los_links(self, uav_xy: torch.Tensor, users_xy: torch.Tensor, altitude_m: float) -> torch.Tensor:
        """LoS state ``[..., N, K]`` of UAVs ``[..., N, 2]`` to users ``[..., K, 2]`` (broadcast), city 0; not kept."""
        shape = torch.broadcast_shapes(uav_xy.shape[:-2], users_xy.shape[:-2]) + (uav_xy.shape[-2], users_xy.shape[-2])
        user = users_xy.double().unsqueeze(-3).expand(*shape, 2)
        uav = uav_xy.double().unsqueeze(-2).expand(*shape, 2)
        start = torch.cat([user.reshape(-1, 2), torch.full((user.numel() // 2, 1), self.user_height_m, dtype=torch.float64)], -1)
        end = torch.cat([uav.reshape(-1, 2), torch.full((uav.numel() // 2, 1), float(altitude_m), dtype=torch.float64)], -1)
        return ~self.blocked(start, end).view(shape)

    def shadowing_db(self, uav_xy: torch.Tensor, users_xy: torch.Tensor) -> torch.Tensor:
        """Shadowing [dB] of the links ``uav_xy`` ``[..., C, 2]`` x ``users_xy`` ``[..., K, 2]``,
        ``[..., C, K]`` (zeros without shadowing)."""
        shape = torch.broadcast_shapes(uav_xy.shape[:-2], users_xy.shape[:-2]) + (uav_xy.shape[-2], users_xy.shape[-2])
        if self.shadow_db is None:
            return torch.zeros(shape)
        g = self.shadow_db.shape[0]

        def cell(xy):
            return (xy / self.shadow_cell_m).floor().long().clamp(0, g - 1)

        cu, ck = cell(uav_xy), cell(users_xy)
        field = self.shadow_db[cu[..., :, None, 0], cu[..., :, None, 1], ck[..., None, :, 0], ck[..., None, :, 1]]
        return field.float().expand(shape)


def _points_key(*tensors) -> str:
    h = hashlib.sha256()
    for t in tensors:
        t = torch.as_tensor(t)
        h.update(str((tuple(t.shape), t.dtype)).encode())
        h.update(t.detach().contiguous().numpy().tobytes())
    return h.hexdigest()


def correlated_field(side_m: float, cell_m: float, decorrelation_m: float, generator: torch.Generator) -> torch.Tensor:
    """A unit-variance Gaussian field on the 4-D lattice (UAV x, y, user x, y) of ``cell_m``
    cells over ``[0, side_m]``, with corr = exp(-L1 lattice distance / d_c), ``[g, g, g, g]``."""
    g = max(1, math.ceil(side_m / cell_m))
    if g**4 > MAX_SHADOW_CELLS:
        raise ConfigError("channel.city.shadowing_cell_m", f"must be >= {side_m / MAX_SHADOW_CELLS ** 0.25:g} m here "
                          f"(the 4-D shadowing lattice over {side_m:g} m would hold more than {MAX_SHADOW_CELLS} cells)", cell_m)
    pos = torch.arange(g, dtype=torch.float64) * cell_m
    chol = torch.linalg.cholesky(torch.exp(-(pos[:, None] - pos[None, :]).abs() / decorrelation_m))
    field = torch.randn(g, g, g, g, generator=generator, dtype=torch.float64)
    for axis in range(4):  # one factor per axis: the covariance is their Kronecker product
        field = torch.movedim(torch.tensordot(chol, field, dims=([1], [axis])), 0, axis)
    return field


def city_for(city_cfg: CityConfig, los_preset: str, side_m: float, scenario_seed: int) -> City:
    """The city of one scenario (drawn from ``scenario_seed + seed_offset``), made once and kept."""
    key = (city_cfg.environment_of(los_preset), float(side_m), int(scenario_seed) + int(city_cfg.seed_offset), city_cfg.user_height_m,
           city_cfg.shadowing_sigma_db, city_cfg.decorrelation_m, city_cfg.shadowing_cell_m)
    if key not in _CITIES:
        if len(_CITIES) >= 8:  # a handful of scenarios per process
            _CITIES.pop(next(iter(_CITIES)))
        g = torch.Generator().manual_seed(key[2])
        _CITIES[key] = City(key[0], side_m, g, 1, city_cfg.user_height_m, city_cfg.shadowing_sigma_db,
                            city_cfg.decorrelation_m, city_cfg.shadowing_cell_m)
    return _CITIES[key]


_CITIES: dict[tuple, City] = {}


def elevation_sample(environment: str, num_cities: int, links_per_bin: int, bin_edges_deg: torch.Tensor, altitude_m: float,
                     generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Links drawn over ``num_cities`` fresh cities, ``links_per_bin`` per city and elevation bin:
    (elevation [deg] ``[B, E, L]``, LoS ``[B, E, L]`` bool, the cities).

    A link's user stands in a street (not on a footprint: the statistical model's terminals are
    outdoors) inside the central part of a city large enough for the lowest bin's ground
    distance; its elevation is uniform in the bin, its azimuth uniform, the UAV at ``altitude_m``.
    """
    edges = bin_edges_deg.double()
    if float(edges[0]) <= 0 or float(edges[-1]) > 90:
        raise ConfigError("bin_edges_deg", "must lie in (0, 90] degrees", bin_edges_deg.tolist())
    spacing, _, _ = grid_geometry(environment)
    lift = altitude_m - 1.5
    reach = lift / math.tan(math.radians(float(edges[0])))  # the longest ground distance drawn
    centre = 4 * spacing  # users in a central square this wide
    side = 2 * reach + centre + 2 * spacing
    city = City(environment, side, generator, num_cities, user_height_m=1.5)
    e, b, n = edges.numel() - 1, num_cities, links_per_bin
    shape = (b, e, n)
    # users: the first of 16 draws per link that is off every footprint (alpha <= 0.5: all 16 on one w.p. < 2e-5)
    tries = (side - centre) / 2 + centre * torch.rand(*shape, 16, 2, generator=generator, dtype=torch.float64)
    cities = torch.arange(b).view(b, 1, 1, 1).expand(*shape, 16)
    street = ~city.on_footprint(tries, cities)
    pick = street.double().argmax(-1, keepdim=True)  # the first street draw (0 if none: kept, so the count is fixed)
    user_xy = tries.gather(-2, pick.unsqueeze(-1).expand(*shape, 1, 2)).squeeze(-2)
    lo, hi = edges[:-1].view(1, e, 1), edges[1:].view(1, e, 1)
    theta = lo + (hi - lo) * torch.rand(*shape, generator=generator, dtype=torch.float64)
    phi = 2 * math.pi * torch.rand(*shape, generator=generator, dtype=torch.float64)
    ground = lift / torch.tan(torch.deg2rad(theta))
    uav_xy = user_xy + ground.unsqueeze(-1) * torch.stack([phi.cos(), phi.sin()], -1)
    start = torch.cat([user_xy, torch.full((*shape, 1), 1.5, dtype=torch.float64)], -1).reshape(-1, 3)
    end = torch.cat([uav_xy, torch.full((*shape, 1), float(altitude_m), dtype=torch.float64)], -1).reshape(-1, 3)
    which = torch.arange(b).view(b, 1, 1).expand(shape).reshape(-1)
    los = ~city.blocked(start, end, which).view(shape)
    return theta, los, city
