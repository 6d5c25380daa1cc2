"""The football pitch's physics, as vmas 1.2.11 computes it with the settings of the paper's fork, in JAX.

The world holds ``N`` spheres in world order (blue agents, red agents, the ball), each with a position and a
velocity, and the collidable lines of the pitch (the four walls beside the goal mouths, and each goal's back,
top and bottom). One step:

1. **forces**: every sphere's action force (already scaled: ``u_multiplier`` for the agents, the anti-stick
   impulse for the ball), plus the contact forces vmas derives for every sphere pair and every sphere-line
   pair. vmas's contact force is a soft penetration: for distance ``d`` between the two points and
   ``d_min`` (the radii, or radius + ``LINE_MIN_DIST`` against a line), ``f = c * k * log(1 + exp((d_min -
   d) / k))`` along the line between them (``c`` = 100, ``k`` = 1e-3), zero when ``d > d_min`` or
   ``d < 1e-6``;
2. **integration** (semi-implicit Euler, one substep): drag first (``v *= 1 - drag``), then ``v += F / m *
   dt``, the speed clamped to the sphere's ``max_speed`` by norm, then ``p += v * dt`` and the position clamped
   to the world's semidims.

**Layout: batch-minor.** Every function here works on a batch of environments whose axis is the *last* one,
with the coordinate axis first: a position or velocity of the world is ``[2, N, *batch]`` float32 (x then y),
a per-sphere scalar ``[N, *batch]``. The constants (radii, masses, the lines) broadcast along the batch, so
XLA's inner loops run over environments and every pair and line is a vector operation over them (the step
was first written for one environment and ``vmap``-ped, which left loops of 2 to 10 innermost: several times
slower on a CPU). ``to_minor`` / ``to_major`` move an env-major array ``[B, ..., 2]`` into this layout and
back; one environment is a batch of one.

No friction, gravity or torque acts (the agents' rotation never changes, so it is not kept). One difference
from vmas, by design: vmas skips a pair for the *whole batch* when every environment has the two farther
apart than their circumscribed radii; here every pair is always evaluated, so an environment's step does not
depend on the others' (they differ only when a sphere is within ``LINE_MIN_DIST`` beyond a line's end in
every environment of the batch at once).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

#: vmas 1.2.11's constants (``vmas.simulator.utils``) and World defaults
LINE_MIN_DIST = 4 / 6e2
COLLISION_FORCE = 100.0
CONTACT_MARGIN = 1e-3
MIN_DIST = 1e-6
DT = 0.1
DRAG = 0.05          # the fork's World(drag=0.05)

f32 = np.float32


class Pitch(NamedTuple):
    """The constants of one pitch: sizes, the spheres' radii, masses and speed limits, and the collidable
    lines (centre, unit direction, half length), all float32 numpy arrays."""

    half_length: float
    half_width: float
    goal_half: float          # goal mouth / 2
    goal_depth: float
    agent_size: float
    ball_size: float
    x_semidim: float
    y_semidim: float
    radius: np.ndarray        # [N]
    mass: np.ndarray          # [N]
    max_speed: np.ndarray     # [N]
    line_pos: np.ndarray      # [L, 2]
    line_dir: np.ndarray      # [L, 2]  (cos rot, sin rot) as float32 computes it
    line_half: np.ndarray     # [L]


def make_pitch(cfg, n_agents: int) -> Pitch:
    """The pitch of a ``FootballConfig`` with ``n_agents`` agents (blue + red) and the ball last."""
    L, W, g, depth, a = cfg.pitch_length, cfg.pitch_width, cfg.goal_size, cfg.goal_depth, cfg.agent_size
    vertical, horizontal = f32(math.pi / 2), f32(0.0)
    lines = []          # (x, y, rot, length): the fork's collidable landmarks, in the order it adds them
    wall = W / 2 - a - g / 2            # walls: right top, left top, right bottom, left bottom
    lines += [(L / 2, W / 4 + g / 4, vertical, wall), (-L / 2, W / 4 + g / 4, vertical, wall),
              (L / 2, -W / 4 - g / 4, vertical, wall), (-L / 2, -W / 4 - g / 4, vertical, wall)]
    lines += [(L / 2 + depth - a, 0.0, vertical, g), (-L / 2 - depth + a, 0.0, vertical, g)]        # backs
    lines += [(L / 2 + depth / 2 - a, g / 2, horizontal, depth), (-L / 2 - depth / 2 + a, g / 2, horizontal, depth),
              (L / 2 + depth / 2 - a, -g / 2, horizontal, depth),
              (-L / 2 - depth / 2 + a, -g / 2, horizontal, depth)]                                    # tops, bottoms
    pos = np.array([[x, y] for x, y, _, _ in lines], np.float32)
    rot = np.array([r for _, _, r, _ in lines], np.float32)
    direction = np.stack([np.cos(rot), np.sin(rot)], axis=-1).astype(np.float32)
    half = np.array([length / 2 for *_, length in lines], np.float32)
    radius = np.array([a] * n_agents + [cfg.ball_size], np.float32)
    mass = np.array([1.0] * n_agents + [cfg.ball_mass], np.float32)
    max_speed = np.array([cfg.max_speed] * n_agents + [cfg.ball_max_speed], np.float32)
    return Pitch(half_length=L / 2, half_width=W / 2, goal_half=g / 2, goal_depth=depth, agent_size=a,
                 ball_size=cfg.ball_size, x_semidim=L / 2 + depth - a, y_semidim=W / 2 - a, radius=radius,
                 mass=mass, max_speed=max_speed, line_pos=pos, line_dir=direction, line_half=half)


def to_minor(x, vector: bool = True) -> jax.Array:
    """An env-major array ``[B, *entity, 2]`` (``vector``) or ``[B, *entity]`` in the batch-minor layout:
    ``[2, *entity, B]`` or ``[*entity, B]``."""
    x = jnp.moveaxis(x, 0, -1)
    return jnp.moveaxis(x, -2, 0) if vector else x


def to_major(x, vector: bool = True) -> jax.Array:
    """``to_minor``'s inverse."""
    if vector:
        x = jnp.moveaxis(x, 0, -2)
    return jnp.moveaxis(x, -1, 0)


def column(values, ndim: int) -> np.ndarray:
    """A float32 constant with one value per entry of the leading axis, shaped to broadcast against an array
    of ``ndim`` axes (that axis first, the rest of size 1)."""
    values = np.asarray(values, np.float32)
    return values.reshape(values.shape + (1,) * (ndim - values.ndim))


def norm(v: jax.Array) -> jax.Array:
    """The Euclidean norm of vectors ``[2, ...]`` (x² + y², in that order)."""
    return jnp.sqrt(v[0] * v[0] + v[1] * v[1])


def dot(a: jax.Array, b: jax.Array) -> jax.Array:
    """The dot product of vectors ``[2, ...]``."""
    return a[0] * b[0] + a[1] * b[1]


def _contact(dx: jax.Array, dy: jax.Array, dist_min) -> tuple[jax.Array, jax.Array]:
    """vmas's contact force on the first body, along (``dx``, ``dy``) (first minus second), x and y apart."""
    dist = jnp.sqrt(dx * dx + dy * dy)
    penetration = jnp.logaddexp(f32(0.0), (dist_min - dist) / f32(CONTACT_MARGIN)) * f32(CONTACT_MARGIN)
    safe = jnp.where(dist < MIN_DIST, f32(1.0), dist)
    touching = (dist >= MIN_DIST) & (dist <= dist_min)
    scale = jnp.where(touching, penetration, f32(0.0))
    return (jnp.where(touching, f32(COLLISION_FORCE) * dx / safe * scale, f32(0.0)),
            jnp.where(touching, f32(COLLISION_FORCE) * dy / safe * scale, f32(0.0)))


def closest_on_lines(pitch: Pitch, pos: jax.Array) -> jax.Array:
    """The closest point of every collidable line to every sphere: ``[2, N, L, *batch]`` for ``pos``
    ``[2, N, *batch]``."""
    extra = pos.ndim - 2                                                  # the batch axes
    line_pos = pitch.line_pos.T.reshape((2, 1, -1) + (1,) * extra)        # [2, 1, L, 1...]
    line_dir = pitch.line_dir.T.reshape((2, 1, -1) + (1,) * extra)
    half = pitch.line_half.reshape((1, -1) + (1,) * extra)                # [1, L, 1...]
    delta = line_pos - pos[:, :, None]                                    # [2, N, L, ...]
    along_dot = dot(delta, line_dir)                                      # [N, L, ...]
    along = jnp.minimum(jnp.abs(along_dot), half)
    return line_pos - jnp.sign(along_dot) * along * line_dir


def contact_forces(pitch: Pitch, pos: jax.Array, line_mask: jax.Array | None = None) -> jax.Array:
    """The sum of every contact force on every sphere ``[2, N, *batch]``: sphere-sphere and sphere-line (only
    the sphere-line pairs where ``line_mask`` ``[N, L]`` is true, when given: how the fidelity benchmark
    applies vmas's batch-wide skip)."""
    extra = pos.ndim - 2
    x, y = pos[0], pos[1]                                                 # [N, ...]
    radius = column(pitch.radius, 1 + extra)                              # [N, 1...]
    dist_min = radius[:, None] + radius[None]                             # [N, N, 1...]: a minus b below
    px, py = _contact(x[:, None] - x[None], y[:, None] - y[None], dist_min)
    closest = closest_on_lines(pitch, pos)                                # [2, N, L, ...]
    lx, ly = _contact(x[:, None] - closest[0], y[:, None] - closest[1], radius[:, None] + f32(LINE_MIN_DIST))
    if line_mask is not None:
        mask = jnp.asarray(line_mask).reshape(np.shape(line_mask) + (1,) * extra)
        lx, ly = jnp.where(mask, lx, f32(0.0)), jnp.where(mask, ly, f32(0.0))
    # a sphere's own pair (distance 0) gives no force (``dist < MIN_DIST``)
    return jnp.stack([jnp.sum(lx, axis=1) + jnp.sum(px, axis=1), jnp.sum(ly, axis=1) + jnp.sum(py, axis=1)])


@jax.named_scope("physics")
def ball_impulse(pitch: Pitch, ball_pos: jax.Array, ball_vel: jax.Array) -> jax.Array:
    """The ball's own action (the fork's anti-stick script): a small push away from a touchline or goal line
    it is slow beside, scaled down by its |y| speed (for both axes, as the fork writes it); no x push inside
    the goal mouth's y-range. ``[2, *batch]`` for the ball's ``[2, *batch]``."""
    thres, vel_thres, impulse = f32(2 * pitch.agent_size), f32(0.1), f32(0.01)

    def near(gap):
        return 1 - jnp.minimum(gap, thres) / thres

    x, y = ball_pos[0], ball_pos[1]
    upper, lower = near(f32(pitch.half_width) - y), near(f32(pitch.half_width) + y)
    right, left = near(f32(pitch.half_length) - x), near(f32(pitch.half_length) + x)
    slow = 1 - jnp.minimum(jnp.abs(ball_vel[1]), vel_thres) / vel_thres
    in_mouth = (y < f32(pitch.goal_half)) & (y > -f32(pitch.goal_half))
    ux = jnp.where(in_mouth, f32(0.0), (left - right) * slow * impulse)
    return jnp.stack([ux, (lower - upper) * slow * impulse])


def integrate(pitch: Pitch, pos: jax.Array, vel: jax.Array, force: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Drag, acceleration, the speed clamp, the move and the world's bounds, in vmas 1.2.11's order."""
    extra = pos.ndim - 2
    mass, max_speed = column(pitch.mass, 1 + extra), column(pitch.max_speed, 1 + extra)
    vel = vel * f32(1 - DRAG)
    vel = vel + force / mass * f32(DT)
    speed = norm(vel)
    clamped = vel / jnp.where(speed > 0, speed, f32(1.0)) * max_speed
    vel = jnp.where(speed > max_speed, clamped, vel)
    pos = pos + vel * f32(DT)
    bound = column([pitch.x_semidim, pitch.y_semidim], pos.ndim)
    return jnp.clip(pos, -bound, bound), vel


def vmas_line_skip(pitch: Pitch, pos_batch) -> np.ndarray:
    """vmas's batch-wide skip of sphere-line pairs, for an env-major batch of positions ``[B, N, 2]``: ``[N, L]``
    true where vmas computes the pair (some environment of the batch has the sphere within the line's half
    length plus its radius of the line's centre)."""
    pos_batch = np.asarray(pos_batch)
    dist = np.linalg.norm(pos_batch[:, :, None] - pitch.line_pos[None, None], axis=-1)       # [B, N, L]
    return ~np.all(dist > (pitch.line_half[None, None] + pitch.radius[None, :, None]), axis=0)


@jax.named_scope("physics")
def step(pitch: Pitch, pos: jax.Array, vel: jax.Array, action_force: jax.Array,
         line_mask: jax.Array | None = None) -> tuple[jax.Array, jax.Array]:
    """One physics step of a batch: ``pos``, ``vel`` and ``action_force`` ``[2, N, *batch]`` (every sphere's
    action, the ball's included)."""
    force = contact_forces(pitch, pos, line_mask) + action_force
    return integrate(pitch, pos, vel, force)
