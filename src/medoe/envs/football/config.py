"""VMAS football (paper section 6 and appendix E; reference spec part B): the 4v4 target and its drills.

Blue is ours: learning agents named by role (``LB``, ``RB``, ``LF``, ``RF``) on a 2 x 1 pitch, attacking
+x, against red agents played by a heuristic AI, no goalkeepers. The reward is sparse and shared by
the team: ``score_reward`` (+1) for a goal, ``concede_reward`` (-1) for conceding; an episode ends on a goal
or after ``max_steps`` (1024) steps. Five discrete actions: 0 no-op, 1 -x, 2 +x, 3 -y, 4 +y.

The drills (spec section B.2, inferred: the authors' env configs were never published):

* ``football-attack``: LF and RF against two AI defenders (RedLB, RedRB) in red's half, the ball at a blue
  agent's feet; the episode ends with 0 reward when the ball enters blue's half (``restrict_half: red``).
* ``football-defence``: LB and RB against two AI attackers (RedLF, RedRF) spawned in blue's half, the ball at
  a red agent's feet; the episode ends with 0 reward once the ball is cleared past halfway
  (``restrict_half: blue``).

Spawn boxes are the fork's ``[x, y, l, w]`` in half-pitch units: a uniform draw over
``[x, x + l] * L/2`` by ``[y, y + w] * W/2``; red boxes are written in red's own frame and mirrored through
the centre of the pitch.

Observations keep one size and meaning across the drills and the target. Per agent, with ``p`` position and
``v`` velocity: ``[p_ego, v_ego]`` then, for each slot, ``[p - p_ego, v - v_ego]``: ``len(blue_roles) - 1``
teammate slots, ``len(red_roles)`` opponent slots and the ball; 36 features for 4 + 4 roles. Where a slot
is empty its four features are 0. ``obs_layout``:

* ``roles`` (default): a slot per role, in ``blue_roles`` (self skipped) and ``red_roles`` order, zeros
  where the role is absent, so LF's teammate RF is in the same slot in the attack drill and the target;
* ``padded``: the authors' fork (spec B.4): present teammates (world order, self skipped) then zeros, present
  opponents then zeros, so slot meanings shift between drill and target.

The global state (MAPPO's critic) is ``[p, v]`` absolute of every role in ``blue_roles`` then ``red_roles``
order, then the ball: 36 features, zeros for absent roles, in both layouts.

Two simulators (``backend``):

* ``jax`` (default): the paper's fork (vmas 1.2.11 physics with the fork's settings, and its heuristic AI,
  which shoots, passes, dribbles and positions off the ball) written in JAX (``physics.py``, ``ai.py``,
  ``env.py``): a ``JaxEnv`` that trains in the compiled stepper like Chainball and Overcooked;
* ``vmas``: PyPI's vmas 1.5.2 with its own AI (which only dribbles; red never shoots) in torch, stepped from
  Python on the host (``vmas_backend.py``; the ``vmas`` extra). Not the paper's opponent: kept for users who
  want upstream VMAS.

This module holds the config and the environment's description, shared by both.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import numpy as np

from ...core.config import ConfigError, param
from ..spec import EnvConfig

BLUE_ROLES = ["LB", "RB", "LF", "RF"]
RED_ROLES = ["RedLB", "RedRB", "RedLF", "RedRF"]
#: The target's boxes (the fork's EPyMARL registration, spec B.2); red boxes in red's own frame.
TARGET_SPAWN = {"LB": [-0.7, 0.2, 0.1, 0.5], "RB": [-0.7, -0.2, 0.1, -0.5],
                "LF": [-0.3, 0.2, 0.1, 0.3], "RF": [-0.3, -0.2, 0.1, -0.3],
                "RedLB": [-0.7, 0.2, 0.1, 0.5], "RedRB": [-0.7, -0.2, 0.1, -0.5],
                "RedLF": [-0.3, 0.2, 0.1, 0.3], "RedRF": [-0.3, -0.2, 0.1, -0.3]}
#: Forwards pushed up into the opponents' half (the fork's interactive attack-drill block, spec B.2).
DRILL_FORWARD_SPAWN = {"LF": [0.2, 0.2, 0.4, 0.3], "RF": [0.2, -0.2, 0.4, -0.3]}
N_ACTIONS = 5
ACTION_NAMES = ("no-op", "-x", "+x", "-y", "+y")


BACKENDS = ("jax", "vmas")
#: keys only one backend reads: refused on the other when set (their default, None, is the backend's own)
VMAS_ONLY = ("torch_threads", "substeps", "ai_strength", "ai_decision_strength", "ai_precision_strength")
JAX_ONLY = ("ai_start_vel_mag", "ai_dribble_speed", "ai_behind_frac")
VMAS_INSTALL = "pip install 'medoe[vmas]'"


@dataclasses.dataclass
class FootballConfig(EnvConfig):
    id: str = "football"
    backend: Literal["jax", "vmas"] = param(
        "jax", doc="jax: the paper's fork (vmas 1.2.11 physics and its AI) in JAX, compiled; vmas: PyPI vmas "
                   "1.5.2 and its dribble-only AI in torch on the host (not the paper's opponent; the vmas extra)")
    agents: list[str] = param(list(BLUE_ROLES), doc="learning (blue) agents, by role; their order is the agent order")
    opponents: list[str] = param(list(RED_ROLES), doc="red agents played by vmas's heuristic AI, by role")
    blue_roles: list[str] = param(list(BLUE_ROLES), doc="every blue role of the target: one observation slot each")
    red_roles: list[str] = param(list(RED_ROLES), doc="every red role of the target: one observation slot each")
    spawn: dict[str, list[float]] = param(
        dict(TARGET_SPAWN), doc="role -> spawn box [x, y, l, w] in half-pitch units (red: in red's frame, mirrored)")
    ball_at_feet: str = param("centre", doc="ball spawn: centre, blue / red (at a random agent's feet of that "
                                            "team, drawn per environment), or an agent's role name")
    ball_rotation: float = param(math.pi / 4, ge=0, le=math.pi,
                                 doc="ball at feet: angle drawn from U(-r, r) about +x (blue) or -x (red)")
    restrict_half: Literal["none", "blue", "red"] = param(
        "none", doc="play is restricted to this half: the episode ends with 0 reward when the ball leaves it")
    obs_layout: Literal["roles", "padded"] = param(
        "roles", doc="roles: a slot per role, zeros where absent; padded: the fork's layout (zeros appended)")
    max_steps: int = param(1024, ge=1, doc="episode length limit (truncation)")
    score_reward: float = param(1.0, doc="reward to every blue agent when blue scores")
    concede_reward: float = param(-1.0, doc="reward to every blue agent when red scores")
    pitch_length: float = param(2.0, gt=0, doc="L")
    pitch_width: float = param(1.0, gt=0, doc="W")
    goal_size: float = param(0.35, gt=0, doc="goal mouth width")
    goal_depth: float = param(0.1, gt=0, doc="goal depth")
    agent_size: float = param(0.025, gt=0, doc="agent radius")
    ball_size: float = param(0.02, gt=0, doc="ball radius")
    ball_mass: float = param(0.1, gt=0, doc="ball mass (fork / vmas 1.2.11: 0.1; vmas 1.5.2's default is 0.25)")
    u_multiplier: float = param(0.1, gt=0, doc="force per unit action")
    max_speed: float = param(0.15, gt=0, doc="agent speed limit")
    ball_max_speed: float = param(0.3, gt=0, doc="ball speed limit")
    ai_start_vel_mag: float | None = param(None, gt=0, doc="jax: the fork's AI start_vel_mag (null = 1.5, "
                                                           "the paper's builtin_ai)")
    ai_dribble_speed: float | None = param(None, gt=0, doc="jax: the fork's AI dribble_speed (null = 0.75)")
    ai_behind_frac: float | None = param(None, ge=0, le=1, doc="jax: the fork's AI initial_vel_dist_behind_"
                                                               "target_frac (null = 0.3)")
    substeps: int | None = param(None, ge=1, doc="vmas: physics substeps per step (null = 1, as the fork and "
                                                 "vmas 1.2.11; vmas 1.5.2's own is 2)")
    ai_strength: float | None = param(None, ge=0, le=1, doc="vmas: 1.5.2's AI speed strength (null = 1)")
    ai_decision_strength: float | None = param(None, ge=0, le=1, doc="vmas: 1.5.2's AI decision strength (null = 1)")
    ai_precision_strength: float | None = param(None, ge=0, le=1,
                                                doc="vmas: 1.5.2's AI precision strength (null = 1)")
    torch_threads: int | None = param(None, ge=1, doc="vmas: torch.set_num_threads when an environment is made "
                                                      "(null = 1)")

    @property
    def n_agents(self) -> int:
        return len(self.agents)

    def validate(self, path: str) -> None:
        p = f"{path}." if path else ""
        if self.backend not in BACKENDS:
            raise ConfigError(f"{p}backend: got {self.backend!r}; expected one of {', '.join(BACKENDS)}")
        unused = JAX_ONLY if self.backend == "vmas" else VMAS_ONLY
        for key in unused:
            if getattr(self, key) is not None:
                other = "jax" if self.backend == "vmas" else "vmas"
                raise ConfigError(f"{p}{key}: got {getattr(self, key)!r}; only the {other} backend reads it "
                                  f"(this config's backend is {self.backend}); remove it or set {p}backend: {other}")
        if self.backend == "vmas":
            import importlib.util
            missing = [m for m in ("torch", "vmas") if importlib.util.find_spec(m) is None]
            if missing:
                raise ConfigError(f"{p}backend: vmas needs {' and '.join(missing)}, which are not installed; "
                                  f"install them with: {VMAS_INSTALL}")
        for name, roles in (("blue_roles", self.blue_roles), ("red_roles", self.red_roles)):
            if not roles or len(set(roles)) != len(roles):
                raise ConfigError(f"{p}{name}: got {roles!r}; expected at least one role, all distinct")
        if set(self.blue_roles) & set(self.red_roles):
            raise ConfigError(f"{p}red_roles: {sorted(set(self.blue_roles) & set(self.red_roles))} are blue roles "
                              f"too; expected names distinct from blue_roles")
        for name, team, roles in (("agents", self.agents, self.blue_roles),
                                  ("opponents", self.opponents, self.red_roles)):
            if not team or len(set(team)) != len(team) or any(a not in roles for a in team):
                raise ConfigError(f"{p}{name}: got {team!r}; expected at least one distinct role from "
                                  f"{', '.join(roles)}")
        for role in [*self.agents, *self.opponents]:
            box = self.spawn.get(role)
            if box is None:
                raise ConfigError(f"{p}spawn: no box for {role!r}; expected a box [x, y, l, w] for every one of "
                                  f"{', '.join([*self.agents, *self.opponents])}")
            if len(box) != 4:
                raise ConfigError(f"{p}spawn.{role}: got {box!r}; expected 4 numbers [x, y, l, w]")
        allowed = ["centre", "blue", "red", *self.agents, *self.opponents]
        if self.ball_at_feet not in allowed:
            raise ConfigError(f"{p}ball_at_feet: got {self.ball_at_feet!r}; expected one of {', '.join(allowed)}")


class FootballTask:
    """What both backends share of a football config (agents, spaces, layouts, spawn boxes, drawing),
    without a simulator: ``env.FootballEnv`` (jax) and ``vmas_backend.VmasFootballTask`` (vmas) build on it.
    Observations are zero-padded at the end to ``obs_pad_to`` features when it is given.
    """

    one_hot_obs = one_hot_state = False
    action_names = ACTION_NAMES
    obs_low, obs_high = -math.inf, math.inf

    def __init__(self, cfg: FootballConfig, obs_pad_to: int | None = None):
        self.cfg = cfg
        self.name = cfg.id
        self.agents = tuple(cfg.agents)
        self.n_actions = N_ACTIONS
        self.max_steps = cfg.max_steps
        nb, nr = len(cfg.agents), len(cfg.opponents)
        self.n_blue, self.n_red = nb, nr
        self.n_entities = nb + nr + 1                      # world order: blue agents, red agents, ball
        ball = nb + nr
        world = {a: i for i, a in enumerate(cfg.agents)} | {a: nb + i for i, a in enumerate(cfg.opponents)}
        index, mask = [], []
        for ego in cfg.agents:
            if cfg.obs_layout == "roles":
                slots = [world.get(r, -1) for r in cfg.blue_roles if r != ego]
                slots += [world.get(r, -1) for r in cfg.red_roles]
            else:   # the fork: present agents in world order, zeros appended per team block
                mates = [world[a] for a in cfg.agents if a != ego]
                slots = mates + [-1] * (len(cfg.blue_roles) - 1 - len(mates))
                reds = [world[a] for a in cfg.opponents]
                slots += reds + [-1] * (len(cfg.red_roles) - len(reds))
            slots.append(ball)
            index.append([max(s, 0) for s in slots])
            mask.append([float(s >= 0) for s in slots])
        #: per agent: the world index of each observation slot, and 0 where the slot is empty
        self.obs_index = np.asarray(index, np.int64)
        self.obs_mask = np.asarray(mask, np.float32)
        state_slots = [world.get(r, -1) for r in [*cfg.blue_roles, *cfg.red_roles]] + [ball]
        self.state_index = np.asarray([max(s, 0) for s in state_slots], np.int64)
        self.state_mask = np.asarray([float(s >= 0) for s in state_slots], np.float32)
        self.raw_obs_dim = 4 + 4 * self.obs_index.shape[1]
        if obs_pad_to is not None and obs_pad_to < self.raw_obs_dim:
            raise ConfigError(f"obs_pad_to: got {obs_pad_to}; {cfg.id}'s observation has {self.raw_obs_dim} "
                              f"features already; expected at least that")
        self.obs_dim = obs_pad_to or self.raw_obs_dim
        self.state_dim = 4 * len(state_slots)
        # spawn boxes of the world's agents: pos = sign * (U * scale + offset)
        half = np.array([cfg.pitch_length / 2, cfg.pitch_width / 2])
        boxes = np.asarray([cfg.spawn[a] for a in [*cfg.agents, *cfg.opponents]], np.float64)
        self.spawn_offset = (boxes[:, :2] * half).astype(np.float32)
        self.spawn_scale = (boxes[:, 2:] * half).astype(np.float32)
        self.spawn_sign = np.array([1.0] * nb + [-1.0] * nr, np.float32)
        # whose feet the ball starts at (world indices; empty: the centre) and their attacking direction
        feet, names = cfg.ball_at_feet, [*cfg.agents, *cfg.opponents]
        if feet == "blue":
            self.ball_team, self.ball_side = list(range(nb)), 1.0
        elif feet == "red":
            self.ball_team, self.ball_side = list(range(nb, nb + nr)), -1.0
        elif feet != "centre":
            k = names.index(feet)
            self.ball_team, self.ball_side = [k], 1.0 if k < nb else -1.0
        else:
            self.ball_team, self.ball_side = [], 1.0

    @property
    def n_agents(self) -> int:
        return len(self.agents)

    def spawn_bounds(self, role: str) -> tuple[tuple[float, float], tuple[float, float]]:
        """((x_lo, x_hi), (y_lo, y_hi)) of a role's spawn box in world coordinates."""
        k = [*self.cfg.agents, *self.cfg.opponents].index(role)
        a = self.spawn_sign[k] * self.spawn_offset[k]
        b = self.spawn_sign[k] * (self.spawn_offset[k] + self.spawn_scale[k])
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        return (float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1]))

    def return_bounds(self) -> tuple[float, float]:
        """(worst, best) team return (sum over agents): the reward range, not a computed optimum. A drill
        restricted to red's half cannot concede, one restricted to blue's half cannot score."""
        n, cfg = self.n_agents, self.cfg
        best = 0.0 if cfg.restrict_half == "blue" else n * cfg.score_reward
        worst = 0.0 if cfg.restrict_half == "red" else n * cfg.concede_reward
        return min(worst, best), max(worst, best)

    def slot_names(self, agent: str) -> list[str]:
        """What each observation slot of ``agent`` holds (``-`` = always zero)."""
        cfg = self.cfg
        world = [*cfg.agents, *cfg.opponents, "ball"]
        i = cfg.agents.index(agent)
        return [world[j] if m else "-" for j, m in zip(self.obs_index[i], self.obs_mask[i])]

    def positions(self, state) -> dict[str, tuple[float, float]]:
        """Where every role of the environment and the ball are in global state ``state`` ``[state_dim]``:
        ``{role: (x, y), ..., "ball": (x, y)}`` (roles absent from this environment are left out)."""
        cfg = self.cfg
        s = np.asarray(state, np.float64).reshape(-1, 4)
        names = [*cfg.blue_roles, *cfg.red_roles, "ball"]
        return {name: (float(s[i, 0]), float(s[i, 1])) for i, name in enumerate(names) if self.state_mask[i]}

    drawn_state = positions      # what render_rgb draws of a state

    def render_rgb(self, state, px_per_unit: int = 200) -> np.ndarray:
        """A ``[H, W, 3]`` uint8 picture of the pitch in global state ``state``: the goals (blue defends the
        left one and attacks +x), the halfway line, the half a drill is restricted to (the other is shaded),
        blue agents and red (vmas AI) agents as discs labelled by role, and the ball. Drawn with Pillow."""
        from PIL import Image, ImageDraw
        cfg, k = self.cfg, px_per_unit
        half_l, half_w, margin, top = cfg.pitch_length / 2, cfg.pitch_width / 2, cfg.goal_depth + 0.05, 0.1
        width, height = int(round(2 * (half_l + margin) * k)), int(round((2 * half_w + 0.05 + top) * k))
        px = lambda x, y: ((x + half_l + margin) * k, (half_w + top - y) * k)      # noqa: E731 (y up)
        img = Image.new("RGB", (width, height), (245, 245, 240))
        draw = ImageDraw.Draw(img)
        shaded = {"red": ", blue's half shaded (the drill ends there)",
                  "blue": ", red's half shaded (the drill ends there)"}.get(cfg.restrict_half, "")
        ai = "the fork's AI" if cfg.backend == "jax" else "vmas 1.5.2's AI"
        draw.text((6, 4), f"blue: ours, attacking ->   red: {ai}{shaded}", fill=(20, 20, 20))
        draw.rectangle([*px(-half_l, half_w), *px(half_l, -half_w)], fill=(70, 150, 70))
        if cfg.restrict_half != "none":       # play ends when the ball leaves this half: shade the other one
            x0, x1 = (0.0, half_l) if cfg.restrict_half == "blue" else (-half_l, 0.0)
            draw.rectangle([*px(x0, half_w), *px(x1, -half_w)], fill=(110, 130, 110))
        white = (250, 250, 250)
        draw.rectangle([*px(-half_l, half_w), *px(half_l, -half_w)], outline=white, width=2)
        draw.line([px(0, half_w), px(0, -half_w)], fill=white, width=2)
        r = 0.15 * k
        cx, cy = px(0, 0)
        draw.ellipse([cx - r, cy - r, cx + r, cy + r], outline=white, width=2)
        g = cfg.goal_size / 2
        for side, colour in ((-1, (60, 90, 200)), (1, (200, 60, 60))):         # blue's goal left, red's right
            x_line, x_back = side * half_l, side * (half_l + cfg.goal_depth)
            box = [*px(min(x_line, x_back), g), *px(max(x_line, x_back), -g)]
            draw.rectangle(box, fill=(235, 235, 235), outline=colour, width=3)
        where = self.positions(state)
        for role, (x, y) in where.items():
            if role == "ball":
                continue
            blue = role in cfg.blue_roles
            rad = cfg.agent_size * k * 1.6
            cx, cy = px(x, y)
            draw.ellipse([cx - rad, cy - rad, cx + rad, cy + rad], fill=(60, 90, 200) if blue else (200, 60, 60),
                         outline=(20, 20, 20))
            draw.text((cx + rad + 1, cy - rad - 8), role, fill=(10, 10, 40) if blue else (90, 10, 10))
        bx, by = px(*where["ball"])
        rad = cfg.ball_size * k * 1.6
        draw.ellipse([bx - rad, by - rad, bx + rad, by + rad], fill=(255, 255, 255), outline=(0, 0, 0), width=2)
        return np.asarray(img)

    def describe(self) -> dict:
        cfg = self.cfg
        lines = []
        for role in [*cfg.agents, *cfg.opponents]:
            (x0, x1), (y0, y1) = self.spawn_bounds(role)
            lines.append(f"{role}: x [{x0:.3f}, {x1:.3f}], y [{y0:.3f}, {y1:.3f}]")
        ai = ("the fork's heuristic AI (vmas 1.2.11 era), in JAX" if cfg.backend == "jax"
              else "vmas 1.5.2's AI, dribble only (not the paper's opponent)")
        return {
            "backend": cfg.backend,
            f"opponents ({ai})": ", ".join(cfg.opponents),
            "actions": ", ".join(f"{i} {n}" for i, n in enumerate(ACTION_NAMES)),
            "reward": f"{cfg.score_reward:+g} scoring, {cfg.concede_reward:+g} conceding (shared by the team)",
            "ball spawn": cfg.ball_at_feet if cfg.ball_at_feet == "centre" else f"at the feet of {cfg.ball_at_feet}",
            "play restricted to half": cfg.restrict_half,
            "observation layout": cfg.obs_layout,
            "observation slots (after [p, v] of self), per agent": [
                f"{a}: {', '.join(self.slot_names(a))}" for a in cfg.agents],
            "global state": ", ".join([*cfg.blue_roles, *cfg.red_roles, "ball"]) + " ([p, v] absolute; absent = 0)",
            "return bounds (team sum)": list(self.return_bounds()),
            "spawn boxes (world coordinates)": lines,
        }


#: the drills' presets (registered in __init__)
_COMMON = dict(blue_roles=list(BLUE_ROLES), red_roles=list(RED_ROLES))
_ATTACK = dict(_COMMON, agents=["LF", "RF"], opponents=["RedLB", "RedRB"], ball_at_feet="blue", restrict_half="red",
               spawn={**DRILL_FORWARD_SPAWN, "RedLB": TARGET_SPAWN["RedLB"], "RedRB": TARGET_SPAWN["RedRB"]})
_DEFENCE = dict(_COMMON, agents=["LB", "RB"], opponents=["RedLF", "RedRF"], ball_at_feet="red", restrict_half="blue",
                spawn={"LB": TARGET_SPAWN["LB"], "RB": TARGET_SPAWN["RB"],
                       "RedLF": DRILL_FORWARD_SPAWN["LF"], "RedRF": DRILL_FORWARD_SPAWN["RF"]})
