"""Built-in demo data, generated with a fixed seed (no downloads, no bpy).

The three scenes stand in for the paper's figures: an argon fluid block with a gas
bubble, cut open (figure 1); tracer particles in a pair of leading-edge vortices behind
a grey seed plane (figure 2); a synthetic LIDaR scan of a bridge over a channel between
wooded hills (figure 3).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

DEFAULT_SIZES = {"argon": 100_000, "vortex": 81_554, "lidar": 2_000_000}


@dataclass
class Surface:
    name: str
    positions: np.ndarray  # (3T, 3) triangle corners
    normals: np.ndarray  # (3T, 3)
    color: tuple


@dataclass
class DemoScene:
    name: str
    positions: np.ndarray  # (N, 3) float64
    radii: np.ndarray  # (N,) float32
    colors: np.ndarray  # (N, 4) float32, linear
    surfaces: list = field(default_factory=list)
    azimuth: float = -50.0  # three-quarter view, degrees
    elevation: float = 28.0
    background: tuple = (0.9, 0.9, 0.9)

    @property
    def count(self) -> int:
        return len(self.positions)


def _fcc(cells: int, spacing: float) -> np.ndarray:
    base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    g = np.stack(np.meshgrid(*(np.arange(cells),) * 3, indexing="ij"), axis=-1).reshape(-1, 1, 3)
    return ((g + base[None]).reshape(-1, 3)) * spacing


def argon(n: int = DEFAULT_SIZES["argon"], seed: int = 1) -> DemoScene:
    """Dense Lennard-Jones-like fluid (reduced density 0.8, sigma = 1): a jittered FCC
    block with a spherical bubble of sparse gas atoms at its centre; the octant facing the
    camera is cut away so the cavity shows."""
    rng = np.random.default_rng(seed)
    density = 0.8
    kept = 1 - 1 / 8 - 7 / 8 * (4 / 3) * np.pi * 0.32**3  # fraction left after cut and bubble
    cells = max(2, int(round((n / kept / 4) ** (1 / 3))))
    spacing = (4 / density) ** (1 / 3)
    pos = _fcc(cells, spacing)
    pos += rng.normal(scale=0.09, size=pos.shape)
    side = cells * spacing
    centre = np.full(3, side / 2)
    rel = pos - centre
    bubble_r = 0.32 * side
    in_bubble = np.linalg.norm(rel, axis=1) < bubble_r
    cut = (rel[:, 0] < 0) & (rel[:, 1] < 0) & (rel[:, 2] > 0)
    liquid = pos[~in_bubble & ~cut]
    gas_n = int(0.02 * density * (4 / 3) * np.pi * bubble_r**3 * 7 / 8)
    d = rng.normal(size=(gas_n * 2, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    gas = d * (bubble_r * rng.uniform(0, 1, size=(gas_n * 2, 1)) ** (1 / 3)) + centre
    grel = gas - centre
    gas = gas[~((grel[:, 0] < 0) & (grel[:, 1] < 0) & (grel[:, 2] > 0))][:gas_n]
    positions = np.concatenate([liquid, gas]) - centre
    colors = np.empty((len(positions), 4), np.float32)
    colors[: len(liquid)] = (0.42, 0.58, 0.85, 1.0)
    colors[len(liquid) :] = (0.95, 0.45, 0.12, 1.0)
    radii = np.full(len(positions), 0.5, np.float32)
    return DemoScene("argon", positions, radii, colors, azimuth=-45.0, elevation=30.0)


def _quad(corners, color, name):
    a, b, c, d = (np.asarray(p, np.float64) for p in corners)
    pos = np.array([a, b, c, a, c, d])
    nrm = np.cross(b - a, c - a)
    nrm /= np.linalg.norm(nrm)
    return Surface(name, pos, np.tile(nrm, (6, 1)).astype(np.float32), color)


def vortex(n: int = DEFAULT_SIZES["vortex"], seed: int = 2) -> DemoScene:
    """Tracers seeded on a plane across a delta wing's wake and carried through its pair of
    counter-rotating leading-edge vortices (Lamb-Oseen cores), shown for four release
    times, with the grey seed plane as a mesh."""
    rng = np.random.default_rng(seed)
    taus = np.array([0.6, 1.2, 1.8, 2.4])
    per = np.full(len(taus), n // len(taus))
    per[: n - per.sum()] += 1
    speed, gamma, core_r = 1.0, 0.45, 0.1
    cores = np.array([[-0.42, 0.32], [0.42, 0.32]])
    spin = np.array([1.0, -1.0])
    parts, cols = [], []
    palette = np.array([[0.12, 0.35, 0.75], [0.9, 0.45, 0.1], [0.15, 0.6, 0.3], [0.75, 0.15, 0.2]])
    for k, (tau, m) in enumerate(zip(taus, per, strict=True)):
        side = int(np.ceil(np.sqrt(m * 2.2)))
        gy, gz = np.meshgrid(np.linspace(-1, 1, side), np.linspace(0.0, 0.7, max(2, side // 2)))
        yz = np.stack([gy.ravel(), gz.ravel()], axis=1)[:m]
        yz = yz + rng.normal(scale=0.004, size=yz.shape)
        out = yz.copy()
        for (cy, cz), s in zip(cores, spin, strict=True):
            rel = yz - (cy, cz)
            r2 = np.sum(rel**2, axis=1)
            near = np.sign(yz[:, 0]) == np.sign(cy)  # each half of the wake belongs to one core
            omega = gamma / (2 * np.pi * np.maximum(r2, 1e-12)) * (1 - np.exp(-r2 / core_r**2))
            ang = s * omega * tau
            ca, sa = np.cos(ang), np.sin(ang)
            rot = np.stack([ca * rel[:, 0] - sa * rel[:, 1], sa * rel[:, 0] + ca * rel[:, 1]], axis=1)
            out = np.where(near[:, None], rot + (cy, cz), out)
        x = speed * tau + 0.08 * np.sin(3 * yz[:, 0]) + rng.normal(scale=0.01, size=m)
        parts.append(np.column_stack([x, out]))
        cols.append(np.tile(np.append(palette[k], 1.0), (m, 1)))
    positions = np.concatenate(parts)
    colors = np.concatenate(cols).astype(np.float32)
    radii = np.full(len(positions), 0.007, np.float32)
    plane = _quad(
        [(0, -1.1, -0.08), (0, 1.1, -0.08), (0, 1.1, 0.78), (0, -1.1, 0.78)], (0.5, 0.5, 0.5, 1.0), "seed plane"
    )
    return DemoScene("vortex", positions, radii, colors, [plane], azimuth=62.0, elevation=22.0)


def lidar(n: int = DEFAULT_SIZES["lidar"], seed: int = 3) -> DemoScene:
    """A synthetic airborne scan: hills on both sides of a channel, a suspension bridge
    (deck, two towers, main cables) across it, and clumps of trees on the hills."""
    rng = np.random.default_rng(seed)
    share = {"terrain": 0.55, "deck": 0.14, "towers": 0.06, "cables": 0.05, "trees": 0.20}
    counts = {k: int(v * n) for k, v in share.items()}
    counts["terrain"] += n - sum(counts.values())
    half_x, half_y = 600.0, 350.0

    def height(x, y):
        bank = 1 / (1 + np.exp(-(np.abs(x) - 330) / 35))
        return 85 * bank * (1 + 0.25 * np.sin(y / 60) * np.cos(x / 90)) - 4 * (1 - bank)

    parts, cols = [], []
    m = counts["terrain"]
    xy = rng.uniform((-half_x, -half_y), (half_x, half_y), size=(m, 2))
    z = height(xy[:, 0], xy[:, 1]) + rng.normal(scale=0.08, size=m)
    parts.append(np.column_stack([xy, z]))
    t = np.clip(z / 100, 0, 1)[:, None]
    water = z < 0.5
    tc = (1 - t) * np.array([0.28, 0.24, 0.14]) + t * np.array([0.22, 0.32, 0.12])
    tc[water] = (0.1, 0.18, 0.28)
    cols.append(tc)

    orange = np.array([0.75, 0.13, 0.04])
    deck_z, deck_w, span = 70.0, 26.0, 470.0
    m = counts["deck"]
    u = rng.uniform(size=m)
    px = rng.uniform(-span, span, size=m)
    top = u < 0.7
    py = np.where(top, rng.uniform(-deck_w / 2, deck_w / 2, m), np.sign(u - 0.85) * deck_w / 2)
    pz = np.where(top, deck_z, deck_z - rng.uniform(0, 7, m))
    parts.append(np.column_stack([px, py, pz]))
    cols.append(np.tile(orange, (m, 1)))

    m = counts["towers"]
    tower_x, leg_y, leg_w, tower_top = 230.0, 13.0, 7.0, 200.0
    tx = rng.choice([-tower_x, tower_x], m) + rng.uniform(-leg_w / 2, leg_w / 2, m)
    ty = rng.choice([-leg_y, leg_y], m) + rng.uniform(-leg_w / 2, leg_w / 2, m)
    base = height(tx, ty)
    tz = rng.uniform(base, tower_top, m)
    beam = rng.uniform(size=m) < 0.12
    ty = np.where(beam, rng.uniform(-leg_y, leg_y, m), ty)
    tz = np.where(beam, rng.choice([110.0, 150.0, 190.0], m) + rng.uniform(0, 5, m), tz)
    parts.append(np.column_stack([tx, ty, tz]))
    cols.append(np.tile(orange, (m, 1)))

    m = counts["cables"]
    cx = rng.uniform(-half_x * 0.92, half_x * 0.92, m)
    sag = np.where(
        np.abs(cx) < tower_x,
        deck_z + 8 + (tower_top - deck_z - 8) * (cx / tower_x) ** 2,
        tower_top - (np.abs(cx) - tower_x) * 0.42,
    )
    cy = rng.choice([-leg_y, leg_y], m) + rng.normal(scale=0.3, size=m)
    parts.append(np.column_stack([cx, cy, sag + rng.normal(scale=0.3, size=m)]))
    cols.append(np.tile(orange * 0.9, (m, 1)))

    m = counts["trees"]
    clumps = 14
    centres = np.column_stack(
        [rng.choice([-1, 1], clumps) * rng.uniform(380, 560, clumps), rng.uniform(-300, 300, clumps)]
    )
    trees_per = 22
    tree_xy = (centres[:, None, :] + rng.normal(scale=22, size=(clumps, trees_per, 2))).reshape(-1, 2)
    crown = rng.uniform(4, 9, len(tree_xy))
    which = rng.integers(0, len(tree_xy), m)
    d = rng.normal(size=(m, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d[:, 2] = np.abs(d[:, 2]) * 1.3 - 0.2
    r = crown[which] * (0.8 + 0.2 * rng.uniform(size=m))
    base = height(tree_xy[which, 0], tree_xy[which, 1])
    pts = np.column_stack([tree_xy[which], base + crown[which] * 1.6]) + d * r[:, None]
    parts.append(pts)
    shade = rng.uniform(0.7, 1.1, size=(m, 1))
    cols.append(np.clip(np.array([0.05, 0.2, 0.04]) * shade, 0, 1))

    positions = np.concatenate(parts)
    colors = np.column_stack([np.concatenate(cols), np.ones(len(positions))]).astype(np.float32)
    spacing = np.sqrt(2 * half_x * 2 * half_y / counts["terrain"])
    radii = np.full(len(positions), 0.6 * spacing, np.float32)
    return DemoScene("lidar", positions, radii, colors, azimuth=-35.0, elevation=32.0, background=(0.75, 0.82, 0.9))


GENERATORS = {"argon": argon, "vortex": vortex, "lidar": lidar}


def make(name: str, size: int | None = None) -> DemoScene:
    if name not in GENERATORS:
        raise ValueError(f"unknown demo {name!r}; choose one of {', '.join(GENERATORS)}")
    if size is not None and size < 1:
        raise ValueError(f"demo size must be at least 1, got {size}")
    return GENERATORS[name](size or DEFAULT_SIZES[name])
