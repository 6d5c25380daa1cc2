"""The paper's opponent: the heuristic football AI of vmas 1.2.11 (``AgentPolicy``) as the fork runs it, in JAX.

Written from what the fork's code does (it is GPL-3.0; none of its lines are here). Red attacks -x. Every
step, each red agent in world order:

1. **possession**: the red agent nearest the ball, looking 0.5 s ahead (``|ball - p + (v_ball - v) * 0.5|``),
   is "in possession" (whether or not a blue agent is nearer);
2. **shoot**: in possession, within 0.6 of the goal's centre, and with at least 3 of 128 lidar beams from the
   ball to the goal mouth unblocked by any other agent, it shoots at the mean unblocked beam, 0.4 beyond the
   goal. Shooting is a two-phase move: *pre-shooting* (get behind the ball on the line of the shot) until the
   agent is behind, level and moving the right way, then *shooting* (run through the ball at a speed that
   grows with the distance); either ends when the ball is touched, reached its target or after 100 timer
   ticks;
3. **pass** to each teammate it can see (within 0.6, a beam unblocked) whose attack value (lane to the goal,
   distance to goal, distance to the nearest opponent) beats the ball's own by more than 0.1;
4. otherwise, **dribble** toward the goal's centre when in possession, or **move** off the ball to the
   better of its current target and one Gaussian sample (sigma 1) around itself, valued by its lanes to the
   ball and goal (weighted by its role, ``linspace(0.5, 1)`` over the team), its separation from teammates
   and the touchlines, and how well it blocks the opponents' lanes to its own goal (weighted by 1 - role);
5. it **stays still** while a teammate shoots (teammates earlier in world order with this step's decision,
   later ones with last step's, as the fork's sequential scripts see them);
6. **control** follows a cubic Hermite spline from where it was when it last chose a target (with a start
   velocity aimed 30% of the way behind the target) to the target and its velocity, 0.01 of the way along:
   ``u = clip(0.5 (p* - p) + 0.5 (v* - v), -1, 1) * u_multiplier``.

The random sample of step 4 comes from the caller's key (``noise`` ``[n_red, 2]``, standard normal), so runs
are deterministic. The fork's quirks are kept: an angular interval that wraps past +-pi covers no beam, the
shooting timer ticks once per shoot/pass evaluation (1 + n_red - 1 times a step while shooting), and the
shot's angle interpolates the beams the wrong way round (``(1 - frac) * beam[ceil] + frac * beam[floor]``).

**Layout** (``physics``'s): a batch of environments on the last axis, the coordinate axis first, so every
red agent's decision is one vector operation over the environments and the agents together (no ``vmap``).
Beam sets are 4 words of 32 bits on the leading axis (``[4, ..., *batch]`` uint32); the interval of beams
between two angles is found from the beams' grid, a uniform guess corrected by comparisons with the beams on
either side, each beam's angle computed exactly (``lidar_angle``: no table look-up), so a lane test is a few
vector operations whatever the number of beams; and an ``argmin`` / ``argmax`` over a few entries is a chain
of comparisons.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .physics import Pitch, column, dot, norm as _norm

f32 = np.float32
BEAMS = 128


def torch_linspace(start: float, end: float, steps: int) -> np.ndarray:
    """``torch.linspace`` as torch 2.x computes it in float32 on a CPU (from both ends, with a fused
    multiply-add): the beams' angles and the roles, bit for bit."""
    start32, end32 = f32(start), f32(end)
    step = f32((end32 - start32) / f32(steps - 1))
    i = np.arange(steps)
    lo = (np.float64(start32) + np.float64(step) * i).astype(np.float32)
    hi = (np.float64(end32) - np.float64(step) * (steps - 1 - i)).astype(np.float32)
    return np.where(i < steps // 2, lo, hi).astype(np.float32)


#: the fork's lidar beams, [-pi, pi)
LIDAR = torch_linspace(-math.pi, math.pi - 2 * math.pi / BEAMS, BEAMS)
_FIRST, _LAST = LIDAR[0], f32(math.pi - 2 * math.pi / BEAMS)
_STEP = f32((_LAST - _FIRST) / f32(BEAMS - 1))          # torch_linspace's step
#: the step cut in two, a high part of 15 significant bits and the rest: each times a beam index (< 2^7) is
#: exact in float32, so ``lidar_angle`` rounds exactly where ``torch_linspace``'s float64 sum does
_STEP_HI = np.array([np.array([_STEP], np.float32).view(np.uint32)[0] & np.uint32(0xFFFFFF00)],
                    np.uint32).view(np.float32)[0]
_STEP_LO = f32(_STEP - _STEP_HI)


def lidar_angle(i) -> jax.Array:
    """``LIDAR[i]`` for int32 beam indices in [0, BEAMS), computed rather than looked up (a gather per lane
    costs more than these few operations); equal to the table bit for bit (a test checks every beam)."""
    x = i.astype(jnp.float32)
    back = f32(BEAMS - 1) - x
    from_start = (_FIRST + _STEP_HI * x) + _STEP_LO * x
    from_end = (_LAST - _STEP_HI * back) - _STEP_LO * back
    return jnp.where(i < BEAMS // 2, from_start, from_end)


class AIParams(NamedTuple):
    """The controller's settings (the fork's ``builtin_ai`` sets the first three; the rest are fixed)."""

    start_vel_mag: float = 1.5
    dribble_speed: float = 0.75
    behind_frac: float = 0.3                 # initial_vel_dist_behind_target_frac
    pos_lookahead: float = 0.01
    vel_lookahead: float = 0.01
    dribble_slowdown_dist: float = 0.25
    ball_pos_eps: float = 0.08
    max_shoot_time: int = 100
    max_shoot_dist: float = 0.6
    valid_start_cos: float = math.cos(math.pi / 4)
    valid_start_dist: float = 0.12
    dist_to_hit_speed: float = 1.7
    touch_eps: float = 0.01
    shoot_on_goal_dist: float = 0.4
    possession_lookahead: float = 0.5
    separation_weight: float = 0.01
    attack_goal_dist_weight: float = 0.35
    attack_defender_dist_weight: float = 0.25
    pass_margin: float = 0.1
    sigma: float = 1.0


class AIState(NamedTuple):
    """What the controller carries between steps, per red agent: in an environment's state env-major
    (``[B, n_red]``, vectors ``[B, n_red, 2]``), inside ``FootballAI.act`` batch-minor (``[n_red, B]``,
    vectors ``[2, n_red, B]``; ``to_minor`` / ``to_major``)."""

    shooting: jax.Array      # bool
    preshoot: jax.Array      # bool
    target_pos: jax.Array    # the spline's end (a vector)
    target_vel: jax.Array
    start_pos: jax.Array     # the spline's start
    start_vel: jax.Array
    timer: jax.Array         # int32: ticks since the shot began

    @staticmethod
    def zeros(n_red: int, batch: tuple = ()) -> "AIState":
        """Empty memory, env-major: ``[*batch, n_red, ...]``."""
        b, v = jnp.zeros((*batch, n_red), bool), jnp.zeros((*batch, n_red, 2), jnp.float32)
        return AIState(b, b, v, v, v, v, jnp.zeros((*batch, n_red), jnp.int32))

    def to_minor(self) -> "AIState":
        from .physics import to_minor
        return AIState(*[to_minor(x, vector=x.ndim == 3) for x in self])

    def to_major(self) -> "AIState":
        from .physics import to_major
        return AIState(*[to_major(x, vector=x.ndim == 3) for x in self])


def _point(xy, ndim: int) -> np.ndarray:
    """A constant point ``[2]`` shaped to broadcast against vectors of ``ndim`` axes."""
    return column(xy, ndim)


# ---- beam sets: the fork's 128-beam boolean lidars, as 4 words of 32 bits on the leading axis (bit j of word w:
# beam 32 w + j) ---------------------------------------------------------------------------------------------------
WORDS = BEAMS // 32
_ALL = np.uint32(0xFFFFFFFF)
#: the first and last beams (the fork's shot ignores them)
EDGES = np.array([1, 0, 0, 1 << 31], np.uint32)
#: bit b of a position index: which bits of a word have it set (for the sum of the set beams' indices)
_INDEX_BITS = np.array([sum(1 << j for j in range(32) if (j >> b) & 1) for b in range(5)], np.uint32)


def _words(values, ndim: int) -> np.ndarray:
    """A constant per word ``[4]`` shaped to broadcast against beam sets of ``ndim`` axes."""
    return np.asarray(values).reshape((WORDS,) + (1,) * (ndim - 1))


def _count_below(value, strict: bool):
    """How many beams lie below a finite or NaN ``value`` (``strict``: ``< value``, else ``<= value``): the grid
    is uniform to an ulp, so the estimate is at most one beam off, and one comparison on each side corrects it
    (exact: the beams compared with ``value`` as the fork compares them; a test counts all 128 instead, at every
    beam's angle and the 10 floats around it and at random angles)."""
    guess = jnp.floor((value - _FIRST) / _STEP).astype(jnp.int32) + 1
    n = jnp.clip(jnp.where(jnp.isfinite(value), guess, 0), 0, BEAMS)
    below = (lambda x: x < value) if strict else (lambda x: x <= value)
    n = jnp.where((n > 0) & ~below(lidar_angle(jnp.maximum(n - 1, 0))), n - 1, n)   # beam n - 1 is not below
    n = jnp.where((n < BEAMS) & below(lidar_angle(jnp.minimum(n, BEAMS - 1))), n + 1, n)       # beam n is
    return n


def _computed_once(lo, hi):
    """The beam interval ``lo <= i < hi`` (int32 arrays) as it is, computed once. XLA's CPU fusion copies a
    chain of cheap operations into each consumer of its result, and an interval's chain (two angles and the
    grid's corrections, about 100 operations) feeds the 4 words of a beam set and every union over other
    agents it enters: up to 32 copies per interval (one such kernel was a third of a 4v4 step's CPU time:
    docs/performance.md). XLA does not duplicate a floating-point division into several consumers, so the
    indices pass through one: a division by a one computed from them (XLA cannot fold it), exact for integers
    below 2^24."""
    lo_f, hi_f = lo.astype(jnp.float32), hi.astype(jnp.float32)
    one = jnp.where(jnp.isnan(lo_f), f32(2.0), f32(1.0))
    return (lo_f / one).astype(jnp.int32), (hi_f / one).astype(jnp.int32)


def _ones_from(k):
    """A word's bits from ``k`` up (all for k <= 0, none for k >= 32)."""
    shifted = jax.lax.shift_left(jnp.uint32(_ALL), jnp.clip(k, 0, 31).astype(jnp.uint32))
    return jnp.where(k >= 32, jnp.uint32(0), shifted)


def _range_words(lo, hi):
    """The beams ``lo <= i < hi`` as words ``[4, ...]``."""
    base = _words(np.arange(WORDS, dtype=np.int32) * 32, lo.ndim + 1)
    return _ones_from(lo[None] - base) & ~_ones_from(hi[None] - base)


def count(beams):
    """How many beams are set: ``[4, ...]`` words -> ``[...]`` int32."""
    return jnp.sum(jax.lax.population_count(beams).astype(jnp.int32), axis=0)


def index_sum(beams):
    """The sum of the set beams' indices ``[...]`` int32."""
    pc = lambda w: jax.lax.population_count(w).astype(jnp.int32)      # noqa: E731
    base = _words(np.arange(WORDS, dtype=np.int32) * 32, beams.ndim)
    within = sum((1 << b) * pc(beams & np.uint32(_INDEX_BITS[b])) for b in range(5))
    return jnp.sum(base * pc(beams) + within, axis=0)


def union(beams, axis: int):
    """The beams set in any of ``beams`` along ``axis`` (an entity axis, not the words'), OR-ed one entity
    after another: XLA's CPU reduction over a middle axis runs without vector instructions (docs/performance.md),
    and the ORs of slices are elementwise."""
    parts = [jax.lax.index_in_dim(beams, i, axis % beams.ndim, keepdims=False) for i in range(beams.shape[axis])]
    out = parts[0]
    for part in parts[1:]:
        out = out | part
    return out


def _beams_between(pos, side1, side2):
    """The beams from ``pos`` inside the angle between the directions to two points (vectors ``[2, ...]`` ->
    words ``[4, ...]``), angles measured as ``atan2(x, y)``: beam i is in when ``less <= angle_i <= greater``;
    an interval that wraps past +-pi covers none (the fork's rule), nor does one with an undefined side (NaN).
    The fork takes the angles of the unit vectors; an angle does not depend on its vector's length, so they are
    taken of the vectors themselves (the same to an ulp or two), and a side at ``pos`` itself, whose unit vector
    is the fork's NaN, is told by its zero length."""
    d1, d2 = side1 - pos, side2 - pos
    a1, a2 = atan2(d1[0], d1[1]), atan2(d2[0], d2[1])
    less, greater = jnp.minimum(a1, a2), jnp.maximum(a1, a2)
    wrap = (greater > f32(math.pi / 2)) & (less < f32(-math.pi / 2))
    at_pos = ((d1[0] == 0) & (d1[1] == 0)) | ((d2[0] == 0) & (d2[1] == 0))
    void = wrap | at_pos | jnp.isnan(less) | jnp.isnan(greater)
    lo, hi = _count_below(less, strict=True), _count_below(greater, strict=False)
    lo, hi = _computed_once(jnp.where(void, 0, lo), jnp.where(void, 0, hi))
    return _range_words(lo, hi)


def sphere_beams(pos, obj_pos, radius):
    """Beams from ``pos`` covering a sphere at ``obj_pos`` (vectors ``[2, ...]``, broadcast together); none
    when the two coincide (the fork's NaN)."""
    disp = obj_pos - pos
    dist = _norm(disp)
    same = dist == 0
    direction = disp / jnp.where(same, f32(1.0), dist)
    normal = jnp.stack([-direction[1], direction[0]])
    beams = _beams_between(pos, obj_pos + normal * radius, obj_pos - normal * radius)
    return jnp.where(same[None], jnp.uint32(0), beams)


_TAN_PI_8 = f32(math.tan(math.pi / 8))
#: Cephes' ``atanf`` polynomial on [-tan(pi/8), tan(pi/8)] (coefficients of z^3, z^5, z^7, z^9)
_ATAN_POLY = (f32(-3.33329491539e-1), f32(1.99777106478e-1), f32(-1.38776856032e-1), f32(8.05374449538e-2))


def atan2(y, x):
    """``arctan2(y, x)`` in float32 as a few vector operations: XLA's CPU ``atan2`` calls the C library once
    per element (about a third of a football step when it did); this is Cephes' ``atanf`` (one division, range
    reduced to |z| <= tan(pi/8) about 0 or pi/4, an odd polynomial), within 3 ulp of the exact value (XLA's:
    1.5), with IEEE's signs of zero (``atan2(+-0, -0) = +-pi``) and NaN in, NaN out."""
    ax, ay = jnp.abs(x), jnp.abs(y)
    big, small = jnp.maximum(ax, ay), jnp.minimum(ax, ay)
    reduce = small > _TAN_PI_8 * big                                  # small / big > tan(pi/8): about pi/4
    num, den = jnp.where(reduce, small - big, small), jnp.where(reduce, small + big, big)
    z = num / jnp.where(den > 0, den, f32(1.0))                       # (0 / 0: both zero, an angle of 0)
    zz = z * z
    c3, c5, c7, c9 = _ATAN_POLY
    r = (((c9 * zz + c7) * zz + c5) * zz + c3) * zz * z + z
    r = jnp.where(reduce, f32(math.pi / 4) + r, r)
    r = jnp.where(ay > ax, f32(math.pi / 2) - r, r)
    r = jnp.where(jnp.signbit(x), f32(math.pi) - r, r)
    r = jnp.where(jnp.signbit(y), -r, r)
    return jnp.where(jnp.isnan(x) | jnp.isnan(y), f32(np.nan), r)


def _first_min(values):
    """``argmin`` over the leading axis (its first minimum), as a one-hot bool ``[n, ...]``: a chain of
    comparisons."""
    best, index = values[0], jnp.zeros(values.shape[1:], jnp.int32)
    for i in range(1, values.shape[0]):
        better = values[i] < best
        best, index = jnp.where(better, values[i], best), jnp.where(better, i, index)
    return jnp.stack([index == i for i in range(values.shape[0])])


class FootballAI:
    """The red controller for one pitch: ``act(pos, vel, state, noise) -> (force, state)`` for a batch-minor
    batch: ``pos``/``vel`` ``[2, N, *batch]`` in world order (blue, red, ball), the memory ``AIState``
    batch-minor, ``noise`` ``[2, n_red, *batch]``; the force ``[2, n_red, *batch]``."""

    def __init__(self, pitch: Pitch, n_blue: int, n_red: int, params: AIParams, u_multiplier: float):
        self.pitch, self.n_blue, self.n_red, self.p = pitch, n_blue, n_red, params
        self.u_multiplier = u_multiplier
        a = pitch.agent_size
        self.r_agent, self.r_ball = f32(a), f32(pitch.ball_size)
        self.reach = f32(pitch.ball_size + a)
        net_x = f32(pitch.half_length + pitch.goal_depth / 2 - a / 2)
        self.target_net = np.array([-net_x, 0], np.float32)               # blue's net: red attacks -x
        self.own_net = np.array([net_x, 0], np.float32)
        self.target_inner = np.array([-net_x + f32(pitch.goal_depth / 2), 0], np.float32)
        self.own_inner = np.array([net_x - f32(pitch.goal_depth / 2), 0], np.float32)
        self.roles = np.array([1.0], np.float32) if n_red == 1 else torch_linspace(0.5, 1.0, n_red)
        self.pitch_x, self.pitch_y = f32(pitch.half_length - a), f32(pitch.half_width - a)
        self.goal_x, self.goal_y = f32(pitch.half_length - a + pitch.goal_depth), f32(pitch.goal_half - a)
        # the Hermite spline's weights of (p0, p1, v0, v1) at u = lookahead, position and velocity
        A = np.array([[2, -2, 1, 1], [-3, 3, -2, -1], [0, 0, 1, 0], [1, 0, 0, 0]], np.float32)
        u, w = f32(params.pos_lookahead), f32(params.vel_lookahead)
        self.h_pos = np.array([u ** 3, u ** 2, u, 1], np.float32) @ A
        self.h_vel = np.array([3 * w ** 2, 2 * w, 1, 0], np.float32) @ A

    # ---- geometry ----------------------------------------------------------------------------------------------
    def net_beams(self, pos, inner):
        half = np.array([0, self.pitch.goal_half], np.float32)
        return _beams_between(pos, _point(inner + half, pos.ndim), _point(inner - half, pos.ndim))

    def clamp(self, pos):
        """The fork's ``clamp_pos``: inside the pitch, or the goal's depth where |y| is within the mouth; and
        whether it moved."""
        y = jnp.clip(pos[1], -self.pitch_y, self.pitch_y)
        inside = jnp.abs(y) < self.goal_y
        x = jnp.where(inside, jnp.clip(pos[0], -self.goal_x, self.goal_x),
                      jnp.clip(pos[0], -self.pitch_x, self.pitch_x))
        return jnp.stack([x, y]), (x != pos[0]) | (y != pos[1])

    @staticmethod
    def _ratio(unblocked, desired):
        return count(unblocked).astype(jnp.float32) / count(desired).astype(jnp.float32)

    # ---- the spline go-to ----------------------------------------------------------------------------------------
    def start_vel(self, target, target_vel, start, magnitude):
        goal_dist = _norm(target - start)
        speed = _norm(target_vel)
        vel_dir = jnp.where(speed > 0, target_vel / jnp.where(speed > 0, speed, 1), target_vel)
        aim = target - vel_dir * (f32(self.p.behind_frac) * goal_dist)
        disp = aim - start
        dist = _norm(disp)
        aim_dir = jnp.where(dist > 0, disp / jnp.where(dist > 0, dist, 1), disp)
        return aim_dir * magnitude

    @jax.named_scope("go_to")
    def go_to(self, s: AIState, me, target, target_vel, start_vel, active) -> AIState:
        if start_vel is None:
            start_vel = self.start_vel(target, target_vel, me, f32(self.p.start_vel_mag))
        pick = lambda new, old: jnp.where(active, new, old)          # noqa: E731
        return s._replace(target_pos=pick(target, s.target_pos), target_vel=pick(target_vel, s.target_vel),
                          start_pos=pick(me, s.start_pos), start_vel=pick(start_vel, s.start_vel))

    def update_dribble(self, s, me, ball, target, active):
        disp = target - ball
        dist = _norm(disp)
        direction = disp / dist
        hit_pos = ball - direction * self.reach
        hit_vel = direction * f32(self.p.dribble_speed)
        start_vel = self.start_vel(hit_pos, hit_vel, me, f32(self.p.start_vel_mag))
        slow = f32(self.p.dribble_slowdown_dist)
        hit_vel = jnp.where(dist <= slow, hit_vel * (dist / slow), hit_vel)
        return self.go_to(s, me, hit_pos, hit_vel, start_vel, active)

    @jax.named_scope("go_to")
    def dribble(self, s, me, ball, target, active):
        reached = active & (_norm(target - ball) <= f32(self.p.ball_pos_eps))
        s = self.go_to(s, me, me, jnp.zeros_like(me), None, reached)
        return self.update_dribble(s, me, ball, target, active & ~reached)

    # ---- shooting and passing ------------------------------------------------------------------------------------
    @jax.named_scope("shoot_or_pass")
    def shoot(self, s: AIState, me, me_vel, ball, target, active) -> AIState:
        """The red agents' state after the fork's ``shoot`` toward ``target`` where ``active``; the timer
        ticks and the time limit applies whether or not ``active``."""
        p = self.p
        disp = target - ball
        dist = _norm(disp)
        shot_dir = disp / dist
        to_ball = ball - me
        ball_dist = _norm(to_ball)
        ratio = jnp.minimum(dist, f32(p.max_shoot_dist)) / f32(p.max_shoot_dist)
        start_dist = f32(p.valid_start_dist) * ratio
        behind = dot(shot_dir, to_ball / ball_dist) > f32(p.valid_start_cos)
        moving = dot(shot_dir, me_vel / _norm(me_vel)) > f32(p.valid_start_cos)
        shooting_now = s.shooting | ((ball_dist > start_dist) & behind & moving)
        pre_now = ~shooting_now
        started = (~s.shooting & shooting_now) | (~s.preshoot & pre_now)
        shooting = jnp.where(active, shooting_now, s.shooting)
        preshoot = jnp.where(active, pre_now, s.preshoot)
        timer = jnp.where(active & started, 0, s.timer)
        timer = timer + (shooting | preshoot).astype(jnp.int32)
        s = s._replace(shooting=shooting, preshoot=preshoot, timer=timer)

        hit_pos = ball - shot_dir * self.reach
        hit_speed = f32(p.dist_to_hit_speed) * ratio
        hit_vel = shot_dir * hit_speed
        start_vel = self.start_vel(hit_pos, hit_vel, me, hit_speed)
        pre_pos = ball - shot_dir * start_dist
        _, off_pitch = self.clamp(pre_pos)
        near_wall = off_pitch & pre_now
        s = self.update_dribble(s, me, ball, target, active & near_wall)
        s = self.go_to(s, me, pre_pos, hit_vel, None, active & pre_now & ~near_wall)
        s = self.go_to(s, me, hit_pos, hit_vel, start_vel, active & shooting_now)

        touched = ball_dist - self.reach < f32(p.touch_eps)
        shooting = s.shooting & ~(active & shooting_now & touched)
        reached = active & (dist <= f32(p.ball_pos_eps))
        over = s.timer > p.max_shoot_time
        return s._replace(shooting=shooting & ~reached & ~over, preshoot=s.preshoot & ~reached & ~over)

    @jax.named_scope("shot_lanes")
    def can_shoot(self, ball, blocked):
        """Whether the shot is on (``blocked``: beams from the ball covered by every other agent, words
        ``[4, ...]``), and where it would go."""
        p = self.p
        goal_dist = _norm(ball - _point(self.target_net, ball.ndim))
        unblocked = self.net_beams(ball, self.target_inner) & ~blocked & ~_words(EDGES, blocked.ndim)
        nf = count(unblocked).astype(jnp.float32)
        total = index_sum(unblocked).astype(jnp.float32)
        midpt = (total - nf * f32(0.5)) / nf + f32(0.5)             # the fork's run-by-run mean, exactly
        midpt = jnp.where(jnp.isnan(midpt), f32(0.0), midpt)
        wide = nf * f32(2 * math.pi / BEAMS) >= f32(2 * math.pi / BEAMS * 3)
        frac = midpt - jnp.floor(midpt)
        angle = ((1 - frac) * lidar_angle(jnp.ceil(midpt).astype(jnp.int32))
                 + frac * lidar_angle(jnp.floor(midpt).astype(jnp.int32)))
        direction = jnp.stack([jnp.sin(angle), jnp.cos(angle)])
        aim = ball + direction * (goal_dist + f32(p.shoot_on_goal_dist))
        return (goal_dist < f32(p.max_shoot_dist)) & wide, aim

    # ---- values ------------------------------------------------------------------------------------------------
    def lane_value(self, ball_beams, goal_beams, blocked):
        desired = ball_beams | goal_beams
        ratio = self._ratio(desired & ~blocked, desired)
        return jnp.where(jnp.isnan(ratio), f32(0.0), ratio)

    @jax.named_scope("off_ball")
    def pos_value(self, tests, red, blue, ball, opp_goal_beams):
        """The fork's ``get_pos_value`` of test positions ``tests`` ``[2, T, n_red, B]`` (test ``t`` of red agent
        ``k``) -> ``[T, n_red, B]``; ``red`` ``[2, n_red, B]``, ``blue`` ``[2, n_blue, B]``, ``ball`` ``[2, B]``,
        ``opp_goal_beams`` ``[4, n_blue, B]`` (each opponent's beams to red's goal)."""
        nr, nb = self.n_red, self.n_blue
        others = jnp.concatenate([red, blue], axis=1)                      # teammates then opposition
        at = tests[:, :, :, None]                                          # [2, T, k, 1, B]
        keep = np.arange(nr + nb)[None, :] != np.arange(nr)[:, None]       # [k, other]: not agent k itself
        blocked = union(jnp.where(keep[:, :, None], sphere_beams(at, others[:, None, None], self.r_agent),
                                  jnp.uint32(0)), 3)                       # [4, T, k, B]
        lane = self.lane_value(sphere_beams(tests, ball[:, None, None], self.r_ball),
                               self.net_beams(tests, self.target_inner), blocked)
        x, y = tests[0], tests[1]
        top, bottom = f32(self.pitch.half_width) - y, y + f32(self.pitch.half_width)
        left, right = x + f32(self.pitch.half_length), f32(self.pitch.half_length) - x
        inv_sq = [jnp.abs(jnp.minimum(top, bottom)) ** -2, jnp.abs(jnp.minimum(left, right)) ** -2]
        mates = _norm(red[:, None, None] - at)                            # [T, k, mate, B]
        own = np.arange(nr)[:, None] == np.arange(nr)[None, :]             # [k, mate]
        inv_sq += [jnp.where(own[:, j, None], f32(0.0), mates[:, :, j] ** -2) for j in range(nr)]
        separation = -sum(inv_sq[1:], inv_sq[0])
        cover = sphere_beams(blue[:, :, None, None], tests[:, None], self.r_agent)   # [4, o, T, k, B]: from each
        opp = f32(0.0)
        for o in range(nb):
            goal_beams = opp_goal_beams[:, o, None, None]
            opp = opp - self._ratio(goal_beams & ~cover[:, o], goal_beams)
        opp = opp / f32(nb)
        role = column(self.roles, 2)                                       # [k, 1]
        return f32(self.p.separation_weight) * separation + role * lane + (1 - role) * opp

    @jax.named_scope("pass_values")
    def attack_value(self, lane, me, blue):
        """``me`` ``[2, n, B]`` (or ``[2, B]``), ``blue`` ``[2, n_blue, B]``."""
        goal = f32(self.p.attack_goal_dist_weight) * -_norm(me - _point(self.target_net, me.ndim))
        gaps = _norm(blue[:, :, None] - me[:, None]) if me.ndim == 3 else _norm(blue - me[:, None])
        return lane + goal + f32(self.p.attack_defender_dist_weight) * jnp.min(gaps, axis=0)

    # ---- one step ----------------------------------------------------------------------------------------------
    @jax.named_scope("ai")
    def act(self, pos, vel, state: AIState, noise) -> tuple[jax.Array, AIState]:
        """Every red agent's force ``[2, n_red, B]`` and the controller's memory after this step (all
        batch-minor). What depends only on the positions is computed once for the team; the agents' decisions
        are computed together along the agent axis; the one thing an agent reads of its teammates' decisions
        (are they shooting?) is applied after, as the fork's one-after-another scripts see it."""
        nb, nr, p = self.n_blue, self.n_red, self.p
        blue, red, ball = pos[:, :nb], pos[:, nb:nb + nr], pos[:, -1]
        red_vel, ball_vel = vel[:, nb:nb + nr], vel[:, -1]
        agents = jnp.concatenate([red, blue], axis=1)                      # teammates then opposition
        n_agents = nr + nb
        at_ball = ball[:, None]                                            # [2, 1, B]

        look = f32(p.possession_lookahead)
        possession = _first_min(_norm(at_ball - red + (ball_vel[:, None] - red_vel) * look))

        from_ball = sphere_beams(at_ball, agents, self.r_agent)            # [4, n_agents, B]
        others = ~np.eye(n_agents, dtype=bool)                             # [i, j]: j is not i
        blocked_but = union(jnp.where(others[:, :, None], from_ball[:, None], jnp.uint32(0)), 2)   # [4, n_agents, B]
        no_beams = jnp.zeros_like(from_ball[:, 0])
        ball_value = self.attack_value(
            self.lane_value(no_beams, self.net_beams(ball, self.target_inner), union(from_ball, 1)), ball, blue)
        # each red agent as a pass receiver: its attack value, and whether the pass is on
        from_red = sphere_beams(red[:, :, None], agents[:, None], self.r_agent)    # [4, nr, n_agents, B]
        red_blocked = union(jnp.where(others[:nr, :, None], from_red, jnp.uint32(0)), 2)
        red_lane = self.lane_value(sphere_beams(red, at_ball, self.r_ball), self.net_beams(red, self.target_inner),
                                   red_blocked)
        red_value = self.attack_value(red_lane, red, blue)                 # [nr, B]
        pass_on = ((_norm(at_ball - red) <= f32(p.max_shoot_dist))
                   & (count(from_ball[:, :nr] & ~blocked_but[:, :nr]).astype(jnp.float32) * f32(2 * math.pi / BEAMS)
                      >= f32(2 * math.pi / BEAMS)))
        pass_better = pass_on & ((red_value - ball_value) > f32(p.pass_margin))
        shot_on, shot_aim = self.can_shoot(at_ball, blocked_but[:, :nr])
        opp_goal_beams = self.net_beams(blue, self.own_inner)              # [4, nb, B]

        # the agents' decisions, agent k on axis 0 of every [nr, B] (vectors [2, nr, B])
        s, has_ball = state, possession
        was_busy = s.shooting | s.preshoot
        s = self.shoot(s, red, red_vel, at_ball, shot_aim, (shot_on & has_ball) | was_busy)
        not_self = np.arange(nr)[:, None] != np.arange(nr)[None, :]       # [t, k]
        for t in range(nr):                                                # passes, teammates in world order
            passed = self.shoot(s, red, red_vel, at_ball, red[:, t, None], pass_better[t] & has_ball)
            s = jax.tree_util.tree_map(lambda a, b: jnp.where(not_self[t, :, None], a, b), passed, s)
        busy = s.shooting | s.preshoot
        tests, _ = self.clamp(jnp.stack([s.target_pos, red + noise * f32(p.sigma)], axis=1))   # [2, T, nr, B]
        values = self.pos_value(tests, red, blue, ball, opp_goal_beams)
        # argmax over the two tests: the first maximum, a NaN counting as the maximum (as jnp.argmax)
        second = ~jnp.isnan(values[0]) & ((values[1] > values[0]) | jnp.isnan(values[1]))
        best = jnp.where(second, tests[:, 1], tests[:, 0])
        s = self.go_to(s, red, best, jnp.zeros_like(red), None, ~has_ball & ~busy)
        s = self.dribble(s, red, at_ball, _point(self.target_net, red.ndim), has_ball & ~busy)
        # stay still while a teammate shoots: earlier teammates as they decided this step, later ones as they
        # were (the fork runs the red agents' scripts one after another)
        teammate_busy = []
        for k in range(nr):
            seen = [busy[j] for j in range(k)] + [was_busy[j] for j in range(k + 1, nr)]
            teammate_busy.append(jnp.any(jnp.stack(seen), axis=0) if seen else jnp.zeros_like(busy[k]))
        still = jnp.stack(teammate_busy) & ~busy
        s = self.go_to(s, red, red, jnp.zeros_like(red), None, still)
        return self.control(s, red, red_vel), s

    @jax.named_scope("go_to")
    def control(self, s: AIState, me, me_vel):
        """The force of the spline follower ``[2, n, B]``, clipped to the action range and scaled."""
        points = (s.start_pos, s.target_pos, s.start_vel, s.target_vel)
        want_pos = sum(f32(w) * q for w, q in zip(self.h_pos, points))
        want_vel = sum(f32(w) * q for w, q in zip(self.h_vel, points))
        u = f32(0.5) * (want_pos - me) + f32(0.5) * (want_vel - me_vel)
        return jnp.clip(u, -1.0, 1.0) * f32(self.u_multiplier)
